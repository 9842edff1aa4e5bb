// The logging (or any) firmware ELF running in simavr as an ATmega168 or
// ATmega328P at 16 MHz, wired as the ELF says (src/onboard/boram_wiring.h:
// the BoRam paper's Tables 6 and 7 with an L293D, or an Uno with a
// TB6612FNG): what the outside world sees of the board. Used by boram-simrig
// (with the plant) and by the firmware tests (which drive the pins
// themselves).
//
// Pins (both wirings): encoders 1A D3 (PD3), 1B D11 (PB3) for the left wheel,
// 2A D2 (PD2), 2B D10 (PB2) for the right; PWM D5 (OC0B, left) and D6 (OC0A,
// right); the direction pins (and the TB6612's STBY) of boram_wiring.h; ADC
// A0-A3 (the IMU) and A5 (the back-emf divider of a drop-weight run) in
// millivolts; D13 is the firmware's debug pin (high while its sampling
// interrupt runs).
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

struct avr_t;
struct avr_irq_t;
struct avr_uart_t;

namespace boram::simrig {

class Mpu6050Model;

inline constexpr std::uint32_t kFcpuHz = 16000000;

// One motor as its driver drives it, read from the Timer0 compare registers
// and the port pins (simavr does not model Timer0's phase-correct PWM).
// L293D: duty is the enable's; enable held low = coast. TB6612: duty is
// PWMx's while IN1 != IN2 (its off-time a short brake); IN1 = IN2 = high, or
// PWM held low, brakes (duty 0); IN1 = IN2 = low or STBY low = coast.
struct MotorDrive {
  double duty = 0;    // signed, [-1, 1]: PWM duty with the inputs' direction
  bool coast = true;  // outputs off
};

struct BoardDrive {
  std::array<MotorDrive, 2> motor{};  // left, right
  double pwm_hz = 0;                  // 0: Timer0 stopped
};

// A boot loader in the boot section at the top of flash (the BOOTRST fuse
// programmed, as on every Arduino): the MCU starts there at every reset, and
// what it writes to flash with SPM stays for the rig's lifetime.
struct BootLoader {
  std::string hex_path;           // empty: no boot loader, the MCU starts at 0
  std::uint32_t start_bytes = 0;  // the boot section's start (a byte address)
};

class AvrRig {
 public:
  // Loads the ELF on the MCU it is built for (formats/elf_device.hpp), or on
  // `mcu` when given and the ELF agrees; likewise the wiring
  // (simrig/elf_device.hpp choose_wiring): `wiring` when given must be the
  // ELF's. With a boot loader the ELF may be empty (erased flash, as a fresh
  // board's; then `mcu` is needed, and the wiring is `wiring` or the
  // paper's) and must end below the boot section. Throws boram::Error naming
  // the file when it cannot.
  explicit AvrRig(const std::string& elf_path, const std::string& mcu = "",
                  const std::string& wiring = "", const BootLoader& boot_loader = {});
  ~AvrRig();
  AvrRig(const AvrRig&) = delete;
  AvrRig& operator=(const AvrRig&) = delete;

  const std::string& mcu() const { return mcu_; }
  const std::string& wiring() const { return wiring_; }  // "l293d" or "tb6612"
  std::uint64_t cycle() const;
  // Runs instructions until the cycle counter reaches `cycle`. Throws
  // boram::Error if the firmware crashes or stops.
  void run_until(std::uint64_t cycle);
  // Resets the MCU as its RESET pin would (simavr's avr_reset, MCUSR's EXTRF
  // set): the firmware (or the boot loader) starts again from its reset
  // vector; flash, the cycle counter, the pins the
  // outside world drives, EEPROM and the bytes already sent are kept, the
  // bytes not yet fed to the UART are lost.
  void reset();
  std::uint64_t resets() const { return resets_; }

  // Encoder channels of wheel 0 (left) / 1 (right), now or at a future cycle
  // (events are applied in order at exactly that cycle).
  void set_encoder(int wheel, bool a, bool b);
  void schedule_encoder(int wheel, std::uint64_t cycle, bool a, bool b);
  std::size_t pending_events() const { return events_.size(); }
  // An ADC input (channel 0-5), in millivolts.
  void set_adc_mV(int channel, double mV);
  // An ADC input as the 10-bit result the firmware must read: simavr converts
  // floor(mV * 1023 / 5000), so this raises ceil(counts * 5000 / 1023) mV.
  void set_adc_counts(int channel, int counts);

  // EEPROM contents, kept through reset() (the ATmega168 has 512 bytes).
  std::vector<std::uint8_t> eeprom(std::size_t offset, std::size_t n) const;
  void set_eeprom(std::size_t offset, const std::vector<std::uint8_t>& bytes);

  // An MPU-6050 on the TWI (A4/A5, simrig/mpu6050_model.hpp), kept by the
  // caller for the rig's life: the master's bus events go to it and its
  // ACKs and bytes come back at once, as simavr's TWI expects.
  void attach_mpu6050(Mpu6050Model& sensor);
  // The sensor holds SDA low (a sensor that hangs mid-byte, a short): from
  // now on a START the firmware asks for never completes, so the TWI raises
  // no interrupt and TWINT stays clear, as on the ATmega, whose TWI waits for
  // a free bus (data sheet 22.7.1). Writes that do not ask for a START (an
  // abort with TWEN cleared, a STOP) still reach simavr's TWI.
  void hold_twi_bus_low();

  BoardDrive drive() const;
  std::uint8_t io_register(int data_address) const;

  // Bytes the firmware sent, in order (taken out by the caller).
  std::deque<std::uint8_t>& uart_out() { return uart_out_; }
  // Bytes for the firmware; fed into the UART as its input buffer allows.
  void uart_send(const std::uint8_t* data, std::size_t n);
  void uart_send(const std::vector<std::uint8_t>& bytes) { uart_send(bytes.data(), bytes.size()); }

  // The debug pin D13: cycles of its rising edges (kept while `record` is
  // set) and the total cycles it spent high.
  struct DebugPin {
    bool record = false;
    std::vector<std::uint64_t> rises;
    std::uint64_t rise_count = 0, high_cycles = 0, last_rise = 0;
    bool high = false;
  };
  DebugPin& debug_pin() { return debug_; }
  // Cycles of Timer1's compare-match A events (while debug_pin().record).
  std::vector<std::uint64_t>& timer1_matches() { return timer1_matches_; }
  // Cycles spent in the TIMER1_COMPA routine so far (vector entry to reti).
  std::uint64_t sampling_isr_cycles() const { return isr_cycles_; }

  // simavr counts 11 bits per byte; the rig corrects the UART's byte time to
  // the real 10 bits (start, 8 data, stop) unless this is cleared.
  bool real_uart_timing = true;

 private:
  struct Event {
    std::uint64_t cycle;
    int wheel;
    bool a, b;
  };
  static void on_uart_byte(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_xon(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_xoff(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_timer1_compare(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_timer1_running(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_debug_pin(avr_irq_t* irq, std::uint32_t value, void* self);
  static void on_twi(avr_irq_t* irq, std::uint32_t value, void* self);
  void apply(const Event& e);
  void arm_event_timer();
  static std::uint64_t on_stop_timer(avr_t* avr, std::uint64_t when, void* self);
  static std::uint64_t on_event_timer(avr_t* avr, std::uint64_t when, void* self);
  void feed_uart();
  void fix_uart_timing();
  void load_boot_loader(const BootLoader& boot);

  std::string mcu_, wiring_;
  avr_t* avr_ = nullptr;
  std::deque<Event> events_;
  std::deque<std::uint8_t> uart_out_, uart_in_;
  bool xon_ = true;
  std::array<std::array<bool, 2>, 2> encoder_{};
  std::uint8_t external_b_ = 0, external_d_ = 0;
  DebugPin debug_;
  std::vector<std::uint64_t> timer1_matches_;
  std::uint64_t isr_entry_ = 0, isr_cycles_ = 0;
  unsigned polls_ = 0;
  std::uint64_t resets_ = 0;
  avr_uart_t* uart_ = nullptr;  // simavr's UART 0 (fix_uart_timing)
  Mpu6050Model* mpu_ = nullptr;
  avr_irq_t* twi_irq_ = nullptr;  // the sensor's side: [0] to the TWI, [1] from it
  bool twi_held_low_ = false;
  void (*twcr_write_)(avr_t*, std::uint16_t, std::uint8_t,
                      void*) = nullptr;  // simavr's own TWCR handler, wrapped
  void* twcr_param_ = nullptr;
  static void on_twcr_write(avr_t* avr, std::uint16_t addr, std::uint8_t v, void* self);
};

}  // namespace boram::simrig
