// The serial line's settings through Linux's termios2 (TCGETS2/TCSETS2 with
// BOTHER): any baud rate, the non-standard 250000 and 1000000 of the
// firmwares included, on a USB serial adapter and a pseudo-terminal alike.
// Kept apart from <termios.h>, whose struct termios clashes with the
// kernel's <asm/termbits.h>.
#pragma once

namespace boram::line {

// Raw 8N1, no flow control, reads that return at once, at `baud` in both
// directions. Returns 0, or the errno of the failing ioctl.
int set_raw_8n1(int fd, int baud);

// The output baud rate the driver holds now (after it rounded the request
// to what its clock can make); -1 with errno set when it cannot be read.
int baud_of(int fd);

}  // namespace boram::line
