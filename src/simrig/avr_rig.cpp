#include "simrig/avr_rig.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>

extern "C" {
#include <simavr/avr_adc.h>
#include <simavr/avr_eeprom.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_twi.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_interrupts.h>
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>
}

#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "formats/intel_hex.hpp"
#include "onboard/boram_wiring.h"
#include "simrig/elf_device.hpp"
#include "simrig/mpu6050_model.hpp"

namespace boram::simrig {
namespace {

// ATmega168/328P data-space addresses.
constexpr int kPortB = 0x25, kPortC = 0x28, kPortD = 0x2B;
constexpr int kTccr0A = 0x44, kTccr0B = 0x45, kOcr0A = 0x47, kOcr0B = 0x48;
constexpr int kUcsr0A = 0xC0, kUbrr0L = 0xC4, kUbrr0H = 0xC5;
constexpr int kTwcr = 0xBC;  // the TWI control register (ATmega168 and 328P alike)

// The pins of src/onboard/boram_wiring.h, the firmware's own table.
#define RIG_STR_(x) #x
#define RIG_STR(x) RIG_STR_(x)
struct Pin {
  char port;
  int bit;
};
#define RIG_PIN(name) \
  Pin { RIG_STR(name##_PORT)[0], name##_BIT }

constexpr int port_address(char port) {
  return port == 'B' ? kPortB : port == 'C' ? kPortC : kPortD;
}

// Encoder pins: A and B for the left and right wheels.
constexpr Pin kEnc[2][2] = {{RIG_PIN(BORAM_ENC_LEFT_A), RIG_PIN(BORAM_ENC_LEFT_B)},
                            {RIG_PIN(BORAM_ENC_RIGHT_A), RIG_PIN(BORAM_ENC_RIGHT_B)}};
constexpr Pin kDebug = RIG_PIN(BORAM_DEBUG);

// The encoder pins on `port`: the rig drives them as external inputs.
constexpr std::uint8_t encoder_mask(char port) {
  std::uint8_t m = 0;
  for (const auto& wheel : kEnc) {
    for (const Pin& p : wheel) {
      if (p.port == port) m = static_cast<std::uint8_t>(m | (1u << p.bit));
    }
  }
  return m;
}

// Each wiring's direction pins (left, right) and the TB6612's STBY.
struct WiringPins {
  bool tb6612;
  Pin in1[2], in2[2];
  Pin stby;
};
const WiringPins kL293d{false,
                        {RIG_PIN(BORAM_L293D_LEFT_IN1), RIG_PIN(BORAM_L293D_RIGHT_IN1)},
                        {RIG_PIN(BORAM_L293D_LEFT_IN2), RIG_PIN(BORAM_L293D_RIGHT_IN2)},
                        {'B', -1}};
const WiringPins kTb6612{true,
                         {RIG_PIN(BORAM_TB6612_LEFT_IN1), RIG_PIN(BORAM_TB6612_RIGHT_IN1)},
                         {RIG_PIN(BORAM_TB6612_LEFT_IN2), RIG_PIN(BORAM_TB6612_RIGHT_IN2)},
                         RIG_PIN(BORAM_TB6612_STBY)};

}  // namespace

// simavr 1.6 does not free its IRQ tables at avr_terminate(): tell the leak
// checker of the sanitizer build (scripts/test.sh) so, for every program
// that links the simulated board.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:avr_init_irq\nleak:avr_irq_register_notify\nleak:avr_extint_irq_notify\n"
         "leak:avr_alloc_irq\nleak:avr_ioport\nleak:avr_make_mcu_by_name\n";
}
// ... and without the table of suppressions used, which it would print on
// stderr at every exit, after a program's one `error:` line.
extern "C" const char* __lsan_default_options() { return "print_suppressions=0"; }

namespace {
// simavr's messages go to stderr, errors only (stdout is
// boram-simrig's "ready PATH" channel).
void quiet_logger(avr_t*, const int level, const char* format, va_list ap) {
  if (level > LOG_ERROR) return;  // not the Timer0 "UNSUPPORTED" warnings (docs/firmware.md)
  std::vfprintf(stderr, format, ap);
}

// Refuses, with the cause, a file that simavr's reader would only answer
// with its own lines on stderr ("could not read", "PATH: Success").
void check_elf(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open the firmware file", path));
  char magic[4] = {};
  in.read(magic, sizeof magic);
  const std::streamsize got = in.gcount();
  if (got == 0) {
    throw Error(
        fmt::format("{}: the firmware file is empty (give the .elf that "
                    "scripts/build-balance-firmware.sh or the firmware build writes)",
                    path));
  }
  if (got < 4 || std::memcmp(magic,
                             "\x7f"
                             "ELF",
                             4) != 0) {
    throw Error(
        fmt::format("{}: not an ELF file (a firmware build writes one: "
                    "firmware_balance.elf or firmware_logger.elf, not a .hex or a text file)",
                    path));
  }
}
// What the rig frees of a simavr MCU: everything avr_init allocated, then the
// MCU itself (avr_make_mcu_by_name's). The destructor's, and the
// constructor's guard while it may still throw.
void free_avr(avr_t* avr) {
  avr_terminate(avr);
  std::free(avr);
}
struct AvrFree {
  void operator()(avr_t* avr) const { free_avr(avr); }
};

// The buffers simavr's ELF reader allocates (all of them also when it fails
// half way): avr_load_firmware copies what it needs.
struct ElfFirmware {
  elf_firmware_t f;
  ElfFirmware() { std::memset(&f, 0, sizeof f); }
  ~ElfFirmware() {
    std::free(f.flash);
    std::free(f.eeprom);
    std::free(f.fuse);
    std::free(f.lockbits);
    for (std::uint32_t i = 0; i < f.symbolcount; ++i) std::free(f.symbol[i]);
    std::free(f.symbol);
  }
  ElfFirmware(const ElfFirmware&) = delete;
  ElfFirmware& operator=(const ElfFirmware&) = delete;
};
}  // namespace

AvrRig::AvrRig(const std::string& elf_path, const std::string& mcu, const std::string& wiring,
               const BootLoader& boot_loader) {
  avr_global_logger_set(&quiet_logger);
  const bool boot = !boot_loader.hex_path.empty();
  if (elf_path.empty()) {
    // Erased flash: only a boot loader runs.
    if (!boot) throw Error("no firmware ELF and no boot loader to run");
    if (mcu.empty()) {
      throw Error(fmt::format("a boot loader alone needs its MCU (--mcu {})",
                              fmt::join(supported_mcus(), " or ")));
    }
    check_mcu(mcu);
    mcu_ = mcu;
    // The firmware the boot loader will be given says nothing here: the
    // wiring is --wiring's, else the paper's.
    wiring_ = wiring.empty() ? std::string(BORAM_L293D_NAME) : wiring;
    check_wiring(wiring_);
  } else {
    check_elf(elf_path);
    mcu_ = choose_mcu(elf_path, mcu);
    wiring_ = choose_wiring(elf_path, wiring);
    if (boot && read_elf_flash_extent(elf_path).end_bytes > boot_loader.start_bytes) {
      throw Error(fmt::format("{}: the firmware reaches past 0x{:04X}, into the boot section",
                              elf_path, boot_loader.start_bytes));
    }
  }
  // Until the constructor returns, a throw (the ELF simavr cannot read, the
  // boot loader) runs no destructor: the guard frees the MCU then.
  std::unique_ptr<avr_t, AvrFree> made(avr_make_mcu_by_name(mcu_.c_str()));
  if (made == nullptr) throw Error(fmt::format("simavr does not know the MCU '{}'", mcu_));
  avr_ = made.get();
  avr_init(avr_);
  if (!elf_path.empty()) {
    ElfFirmware firmware;
    if (elf_read_firmware(elf_path.c_str(), &firmware.f) != 0) {
      throw Error(fmt::format("{}: cannot read the firmware ELF", elf_path));
    }
    avr_load_firmware(avr_, &firmware.f);
  }
  if (boot) load_boot_loader(boot_loader);
  avr_->frequency = kFcpuHz;
  avr_->vcc = avr_->avcc = avr_->aref = 5000;
  // simavr paces a sleeping CPU to real time with usleep(); the callers pace
  // (or not) themselves.
  avr_->sleep = [](avr_t*, avr_cycle_count_t) {};
  avr_->log = 0;  // simavr's own messages (e.g. Timer0 "UNSUPPORTED") stay quiet

  // Raw UART bytes (not simavr's line-buffered console).
  std::uint32_t flags = 0;
  avr_ioctl(avr_, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~static_cast<std::uint32_t>(AVR_UART_FLAG_STDIO);
  // Nor simavr's usleep at each poll of an empty receiver: a boot loader
  // polling RXC (ATmegaBOOT) would run at a fiftieth of real time. The
  // callers pace the rig themselves.
  flags &= ~static_cast<std::uint32_t>(AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr_, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          &AvrRig::on_uart_byte, this);
  avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                          &AvrRig::on_xon, this);
  avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                          &AvrRig::on_xoff, this);
  avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_IOPORT_GETIRQ(kDebug.port), kDebug.bit),
                          &AvrRig::on_debug_pin, this);
  // TIMER1_COMPA is vector 11 on the ATmega168/328P: its 'pending' IRQ rises
  // at the compare match, its 'running' IRQ spans the interrupt routine.
  avr_irq_t* vector = avr_get_interrupt_irq(avr_, 11);
  avr_irq_register_notify(vector + AVR_INT_IRQ_PENDING, &AvrRig::on_timer1_compare, this);
  avr_irq_register_notify(vector + AVR_INT_IRQ_RUNNING, &AvrRig::on_timer1_running, this);
  // Encoders start at channel state 00; the IMU at mid-scale.
  for (int w = 0; w < 2; ++w) set_encoder(w, false, false);
  for (int ch = 0; ch < 4; ++ch) set_adc_mV(ch, 2500);
  made.release();  // the rig's own from here: the destructor frees it
}

AvrRig::~AvrRig() {
  if (avr_ != nullptr) free_avr(avr_);
}

void AvrRig::load_boot_loader(const BootLoader& boot) {
  const HexImage image = read_intel_hex(boot.hex_path);
  const std::uint32_t flash_bytes = avr_->flashend + 1;
  if (boot.start_bytes == 0 || boot.start_bytes >= flash_bytes || boot.start_bytes % 256 != 0) {
    throw Error(fmt::format("{}: boot section start 0x{:04X} is not in the {}'s flash",
                            boot.hex_path, boot.start_bytes, mcu_));
  }
  // Every chunk inside the boot section before any is copied (in 64 bits:
  // a chunk's end may lie past 4 GiB).
  for (const HexChunk& c : image.chunks) {
    const std::uint64_t end = std::uint64_t{c.address_bytes} + c.data.size();
    if (c.address_bytes < boot.start_bytes || end > flash_bytes) {
      throw Error(fmt::format(
          "{}: holds bytes from 0x{:04X} to 0x{:04X}, outside the {}'s boot section (0x{:04X} "
          "to 0x{:04X}); is it the boot loader for this MCU?",
          boot.hex_path, image.begin_bytes(), image.end_bytes(), mcu_, boot.start_bytes,
          flash_bytes));
    }
  }
  for (const HexChunk& c : image.chunks) {
    std::memcpy(avr_->flash + c.address_bytes, c.data.data(), c.data.size());
  }
  // BOOTRST: every reset starts the boot loader; all of flash may run
  // (simavr would otherwise stop at the end of the loaded ELF).
  avr_->reset_pc = boot.start_bytes;
  avr_->pc = boot.start_bytes;
  avr_->codeend = avr_->flashend;
}

std::uint64_t AvrRig::cycle() const { return avr_->cycle; }

void AvrRig::attach_mpu6050(Mpu6050Model& sensor) {
  mpu_ = &sensor;
  static const char* names[2] = {"8>mpu6050.out", "32<mpu6050.in"};
  twi_irq_ = avr_alloc_irq(&avr_->irq_pool, 0, 2, names);
  avr_irq_register_notify(twi_irq_ + TWI_IRQ_OUTPUT, &AvrRig::on_twi, this);
  avr_connect_irq(twi_irq_ + TWI_IRQ_INPUT,
                  avr_io_getirq(avr_, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
  avr_connect_irq(avr_io_getirq(avr_, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                  twi_irq_ + TWI_IRQ_OUTPUT);
  // TWCR's write goes through the rig first (hold_twi_bus_low): simavr keeps
  // one handler per I/O address, so the rig wraps the TWI's own.
  auto& w = avr_->io[AVR_DATA_TO_IO(kTwcr)].w;
  twcr_write_ = w.c;
  twcr_param_ = w.param;
  w.c = &AvrRig::on_twcr_write;
  w.param = this;
}

void AvrRig::hold_twi_bus_low() { twi_held_low_ = true; }

void AvrRig::on_twcr_write(avr_t* avr, std::uint16_t addr, std::uint8_t v, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  constexpr std::uint8_t kTwint = 0x80, kTwsta = 0x20;
  if (rig->twi_held_low_ && (v & kTwsta) != 0) {
    avr->data[addr] = static_cast<std::uint8_t>(v & ~kTwint);  // waiting for the bus
    return;
  }
  rig->twcr_write_(avr, addr, v, rig->twcr_param_);
}

// simavr 1.6's TWI master (avr_twi.c) announces an address byte as
// TWI_COND_START with the byte in `addr`, each byte written as TWI_COND_WRITE,
// each byte it wants as TWI_COND_READ, the STOP as TWI_COND_STOP; it takes
// the slave's answer (TWI_COND_ACK, or TWI_COND_READ with the byte) only
// within that very call, and an unanswered address or byte as a NACK.
void AvrRig::on_twi(avr_irq_t*, std::uint32_t value, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  avr_twi_msg_irq_t m;
  m.u.v = value;
  Mpu6050Model& s = *rig->mpu_;
  avr_irq_t* to_twi = rig->twi_irq_ + TWI_IRQ_INPUT;
  const std::uint8_t cond = static_cast<std::uint8_t>(m.u.twi.msg);
  const auto addr = static_cast<std::uint8_t>(m.u.twi.addr);
  if (cond & TWI_COND_STOP) s.stop();
  if (cond & TWI_COND_START) {
    if (s.start(addr)) avr_raise_irq(to_twi, avr_twi_irq_msg(TWI_COND_ACK, addr, 1));
    return;
  }
  if (cond & TWI_COND_WRITE) {
    if (s.write(static_cast<std::uint8_t>(m.u.twi.data))) {
      avr_raise_irq(to_twi, avr_twi_irq_msg(TWI_COND_ACK, addr, 1));
    }
  } else if (cond & TWI_COND_READ) {
    avr_raise_irq(to_twi, avr_twi_irq_msg(TWI_COND_READ, addr, s.read()));
  }
}

std::vector<std::uint8_t> AvrRig::eeprom(std::size_t offset, std::size_t n) const {
  // simavr 1.6's EEPROM ioctls answer -1 when done and -2 for a bad range;
  // GET points `ee` at its own memory.
  avr_eeprom_desc_t d{};
  d.offset = static_cast<std::uint16_t>(offset);
  d.size = static_cast<std::uint32_t>(n);
  if (avr_ioctl(avr_, AVR_IOCTL_EEPROM_GET, &d) == -2 || d.ee == nullptr) {
    throw Error("simavr: cannot read the EEPROM");
  }
  return std::vector<std::uint8_t>(d.ee, d.ee + n);
}

void AvrRig::set_eeprom(std::size_t offset, const std::vector<std::uint8_t>& bytes) {
  avr_eeprom_desc_t d{};
  d.offset = static_cast<std::uint16_t>(offset);
  d.size = static_cast<std::uint32_t>(bytes.size());
  if (avr_ioctl(avr_, AVR_IOCTL_EEPROM_GET, &d) == -2 || d.ee == nullptr) {
    throw Error("simavr: cannot write the EEPROM");
  }
  std::copy(bytes.begin(), bytes.end(), d.ee);  // simavr's own memory
}

std::uint8_t AvrRig::io_register(int data_address) const { return avr_->data[data_address]; }

void AvrRig::on_uart_byte(avr_irq_t*, std::uint32_t value, void* self) {
  static_cast<AvrRig*>(self)->uart_out_.push_back(static_cast<std::uint8_t>(value));
}
void AvrRig::on_xon(avr_irq_t*, std::uint32_t, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  rig->xon_ = true;
  rig->feed_uart();
}
void AvrRig::on_xoff(avr_irq_t*, std::uint32_t, void* self) {
  static_cast<AvrRig*>(self)->xon_ = false;
}
void AvrRig::on_debug_pin(avr_irq_t*, std::uint32_t value, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  DebugPin& d = rig->debug_;
  bool high = value != 0;
  if (high == d.high) return;
  d.high = high;
  const std::uint64_t now = rig->avr_->cycle;
  if (high) {
    d.last_rise = now;
    ++d.rise_count;
    if (d.record) d.rises.push_back(now);
  } else {
    d.high_cycles += now - d.last_rise;
  }
}

void AvrRig::on_timer1_compare(avr_irq_t*, std::uint32_t value, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  if (value != 0 && rig->debug_.record) rig->timer1_matches_.push_back(rig->avr_->cycle);
}
void AvrRig::on_timer1_running(avr_irq_t*, std::uint32_t value, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  if (value != 0) {
    rig->isr_entry_ = rig->avr_->cycle;
  } else if (rig->isr_entry_ != 0) {
    rig->isr_cycles_ += rig->avr_->cycle - rig->isr_entry_;
    rig->isr_entry_ = 0;
  }
}

void AvrRig::uart_send(const std::uint8_t* data, std::size_t n) {
  uart_in_.insert(uart_in_.end(), data, data + n);
  feed_uart();
}

void AvrRig::feed_uart() {
  avr_irq_t* input = avr_io_getirq(avr_, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  // A few bytes at a time: simavr's input FIFO signals XOFF when full.
  int budget = 8;
  while (xon_ && !uart_in_.empty() && budget-- > 0) {
    std::uint8_t b = uart_in_.front();
    uart_in_.pop_front();
    avr_raise_irq(input, b);
  }
}

void AvrRig::fix_uart_timing() {
  const std::uint16_t ubrr =
      static_cast<std::uint16_t>(avr_->data[kUbrr0L] | ((avr_->data[kUbrr0H] & 0x0f) << 8));
  const bool u2x = (avr_->data[kUcsr0A] & 0x02) != 0;
  // Compared with what simavr holds rather than remembered: simavr sets its
  // own value at every baud change and at every reset, including the
  // watchdog resets a boot loader makes, which the rig does not see.
  const std::uint64_t want = 10ull * (u2x ? 8u : 16u) * (ubrr + 1u);
  if (uart_ == nullptr) {
    for (avr_io_t* io = avr_->io_port; io != nullptr; io = io->next) {
      if (io->kind != nullptr && std::strcmp(io->kind, "uart") == 0) {
        uart_ = reinterpret_cast<avr_uart_t*>(io);
      }
    }
  }
  if (uart_ != nullptr && uart_->cycles_per_byte != want) uart_->cycles_per_byte = want;
}

// Cycle timers stop simavr's fast-forward through sleep at exactly the
// cycles that matter: the end of a run_until and the next pin event.
avr_cycle_count_t AvrRig::on_stop_timer(avr_t*, avr_cycle_count_t, void*) { return 0; }

avr_cycle_count_t AvrRig::on_event_timer(avr_t* avr, avr_cycle_count_t, void* self) {
  auto* rig = static_cast<AvrRig*>(self);
  while (!rig->events_.empty() && rig->events_.front().cycle <= avr->cycle) {
    rig->apply(rig->events_.front());
    rig->events_.pop_front();
  }
  return rig->events_.empty() ? 0 : rig->events_.front().cycle;
}

void AvrRig::arm_event_timer() {
  avr_cycle_timer_cancel(avr_, &AvrRig::on_event_timer, this);
  if (events_.empty()) return;
  const std::uint64_t when = events_.front().cycle;
  avr_cycle_timer_register(avr_, when > avr_->cycle ? when - avr_->cycle : 1,
                           &AvrRig::on_event_timer, this);
}

void AvrRig::run_until(std::uint64_t target) {
  if (target > avr_->cycle) {
    avr_cycle_timer_cancel(avr_, &AvrRig::on_stop_timer, this);
    avr_cycle_timer_register(avr_, target - avr_->cycle, &AvrRig::on_stop_timer, this);
  }
  while (avr_->cycle < target) {
    while (!events_.empty() && events_.front().cycle <= avr_->cycle) {
      apply(events_.front());
      events_.pop_front();
    }
    int state = avr_run(avr_);
    if (state == cpu_Done || state == cpu_Crashed) {
      throw Error(fmt::format("simavr: the firmware {} at cycle {}",
                              state == cpu_Done ? "stopped" : "crashed", avr_->cycle));
    }
    if (++polls_ >= 64) {
      polls_ = 0;
      if (real_uart_timing) fix_uart_timing();
      if (!uart_in_.empty()) feed_uart();
    }
  }
  while (!events_.empty() && events_.front().cycle <= avr_->cycle) {
    apply(events_.front());
    events_.pop_front();
  }
}

void AvrRig::reset() {
  const std::uint64_t now = avr_->cycle;
  avr_reset(avr_);
  avr_->cycle = now;  // simavr 1.6 keeps it too; the plant's clock relies on it
  // An external reset: optiboot waits for the host only after one (else it
  // starts the sketch at once), as after DTR's pulse on a board.
  avr_regbit_set(avr_, avr_->reset_flags.extrf);
  ++resets_;
  uart_in_.clear();
  xon_ = true;
  isr_entry_ = 0;
  // avr_reset cancelled every cycle timer and reset the ports: the encoder
  // levels are driven again and the pending edges rescheduled.
  for (int w = 0; w < 2; ++w) set_encoder(w, encoder_[w][0], encoder_[w][1]);
  arm_event_timer();
}

void AvrRig::set_encoder(int wheel, bool a, bool b) { apply({avr_->cycle, wheel, a, b}); }

void AvrRig::schedule_encoder(int wheel, std::uint64_t cycle, bool a, bool b) {
  if (cycle <= avr_->cycle) {
    apply({cycle, wheel, a, b});
    return;
  }
  // Events arrive nearly in order; keep the queue sorted.
  auto it = events_.end();
  while (it != events_.begin() && std::prev(it)->cycle > cycle) --it;
  const bool first = it == events_.begin();
  events_.insert(it, Event{cycle, wheel, a, b});
  if (first) arm_event_timer();
}

void AvrRig::apply(const Event& e) {
  encoder_[e.wheel] = {e.a, e.b};
  const bool level[2] = {e.a, e.b};
  for (int ch = 0; ch < 2; ++ch) {
    const char port = kEnc[e.wheel][ch].port;
    const int bit = kEnc[e.wheel][ch].bit;
    std::uint8_t& external = port == 'B' ? external_b_ : external_d_;
    external =
        static_cast<std::uint8_t>(level[ch] ? (external | (1u << bit)) : (external & ~(1u << bit)));
    // The pins have pull-ups: simavr snaps them back high on a port write
    // unless the external value is set too.
    avr_ioport_external_t ext;
    std::memset(&ext, 0, sizeof ext);
    ext.name = static_cast<unsigned long>(port) & 0x7f;
    ext.mask = encoder_mask(port);
    ext.value = external & ext.mask;
    avr_ioctl(avr_, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
    avr_raise_irq(avr_io_getirq(avr_, AVR_IOCTL_IOPORT_GETIRQ(port), bit), level[ch] ? 1 : 0);
  }
}

void AvrRig::set_adc_mV(int channel, double mV) {
  const double clamped = std::fmin(5000.0, std::fmax(0.0, mV));
  avr_raise_irq(avr_io_getirq(avr_, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + channel),
                static_cast<std::uint32_t>(std::lround(clamped)));
}

void AvrRig::set_adc_counts(int channel, int counts) {
  const int c = std::min(1023, std::max(0, counts));
  const std::uint32_t mV = static_cast<std::uint32_t>((c * 5000 + 1022) / 1023);
  avr_raise_irq(avr_io_getirq(avr_, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + channel), mV);
}

BoardDrive AvrRig::drive() const {
  BoardDrive d;
  const std::uint8_t tccr0a = avr_->data[kTccr0A], tccr0b = avr_->data[kTccr0B];
  const std::uint8_t portd = avr_->data[kPortD];
  const int cs = tccr0b & 0x07;
  const bool phase_correct = (tccr0a & 0x03) == 0x01;
  if (cs == 1) d.pwm_hz = kFcpuHz / (phase_correct ? 510.0 : 256.0);
  if (cs == 2) d.pwm_hz = kFcpuHz / 8.0 / (phase_correct ? 510.0 : 256.0);
  // Enable duty: from the compare register while its output is connected
  // (COM0x1 set, non-inverting), else the port bit.
  auto enable = [&](int com_bit, int ocr, int port_bit) {
    if ((tccr0a & (1u << com_bit)) != 0 && cs != 0) return avr_->data[ocr] / 255.0;
    return (portd & (1u << port_bit)) != 0 ? 1.0 : 0.0;
  };
  const double en[2] = {enable(5, kOcr0B, BORAM_LEFT_PWM_BIT),
                        enable(7, kOcr0A, BORAM_RIGHT_PWM_BIT)};
  const WiringPins& w = wiring_ == BORAM_TB6612_NAME ? kTb6612 : kL293d;
  auto high = [&](const Pin& p) { return (avr_->data[port_address(p.port)] & (1u << p.bit)) != 0; };
  for (int m = 0; m < 2; ++m) {
    const bool in1 = high(w.in1[m]), in2 = high(w.in2[m]);
    if (w.tb6612) {
      // The TB6612FNG's truth table: STBY low, or IN1 = IN2 = L, outputs off;
      // IN1 = IN2 = H short brake; IN1 != IN2 drives while PWM is high and
      // short-brakes while it is low (slow decay, the plant's BridgeChip).
      if (!high(w.stby) || (!in1 && !in2)) {
        d.motor[m] = {0.0, true};
      } else if (in1 == in2 || en[m] <= 0) {
        d.motor[m] = {0.0, false};
      } else {
        d.motor[m] = {in1 ? en[m] : -en[m], false};
      }
    } else if (en[m] <= 0) {
      d.motor[m] = {0.0, true};  // L293D enable low: outputs off
    } else if (in1 == in2) {
      d.motor[m] = {0.0, false};  // brake: both outputs at the same level
    } else {
      d.motor[m] = {in1 ? en[m] : -en[m], false};
    }
  }
  return d;
}

}  // namespace boram::simrig
