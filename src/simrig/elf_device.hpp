// The MCUs boram-simrig runs, and which of them to run an ELF on (from the
// device record formats/elf_device.hpp reads).
#pragma once

#include <string>
#include <vector>

namespace boram::simrig {

// The MCUs the rig simulates (simavr's names, at 16 MHz): the ATmega168 of the
// Diecimila and the ATmega328P of the Uno and the Nano.
const std::vector<std::string>& supported_mcus();

// The MCU to simulate `elf_path` on: `requested` (empty: the ELF's own)
// checked against the ELF's record. Throws boram::Error, naming the file and
// what to do, for an MCU the rig does not simulate, a request the ELF was not
// built for, or an ELF that does not say and no request.
std::string choose_mcu(const std::string& elf_path, const std::string& requested);

}  // namespace boram::simrig
