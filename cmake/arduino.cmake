# Building an Arduino sketch with Debian's avr-gcc and Arduino core through
# Arduino.mk (arduino-mk), for cmake/firmware.cmake (the logger) and
# cmake/firmware_balance.cmake (the balancing firmware). Sets
# BORAM_ARDUINO_FOUND when the toolchain is there.
find_program(BORAM_AVR_GCC avr-gcc)
find_program(BORAM_AVR_SIZE avr-size)
set(BORAM_ARDUINO_MK /usr/share/arduino/Arduino.mk CACHE FILEPATH "Arduino.mk of arduino-mk")
set(BORAM_ARDUINO_DIR /usr/share/arduino CACHE PATH "Arduino core (arduino-core-avr)")
# Another build tree of this checkout whose firmware images this one takes
# instead of building them again (scripts/test.sh: the sanitizer build takes
# the release build's; the images do not depend on the host's flags).
set(BORAM_FIRMWARE_FROM "" CACHE PATH "Build tree to take the firmware images from")
if(BORAM_AVR_GCC AND BORAM_AVR_SIZE AND EXISTS ${BORAM_ARDUINO_MK}
   AND EXISTS ${BORAM_ARDUINO_DIR}/hardware/arduino/avr/cores/arduino)
  set(BORAM_ARDUINO_FOUND TRUE)
else()
  set(BORAM_ARDUINO_FOUND FALSE)
  if(BORAM_REQUIRE_SIMULATED_BOARD)
    message(FATAL_ERROR
            "BORAM_REQUIRE_SIMULATED_BOARD: the AVR toolchain or the Arduino core is missing "
            "(avr-gcc: ${BORAM_AVR_GCC}, avr-size: ${BORAM_AVR_SIZE}, ${BORAM_ARDUINO_MK}, "
            "${BORAM_ARDUINO_DIR}/hardware/arduino/avr/cores/arduino); scripts/setup.sh installs "
            "gcc-avr, binutils-avr, avr-libc, arduino-mk and arduino-core-avr")
  endif()
endif()

# boram_mcu_budget(MCU) sets, in the caller's scope, BORAM_MCU_BOARD_TAG,
# BORAM_MCU_BOARD_SUB, BORAM_MCU_FLASH_LIMIT and BORAM_MCU_RAM_LIMIT from
# MCU's BORAM_MCU row of src/formats/boards.def, the one table of boards and
# AVRs (boram flash and boram-simrig read the same rows).
set(BORAM_BOARDS_DEF ${PROJECT_SOURCE_DIR}/src/formats/boards.def)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${BORAM_BOARDS_DEF})
function(boram_mcu_budget mcu)
  file(STRINGS ${BORAM_BOARDS_DEF} rows REGEX "^BORAM_MCU\\(\"${mcu}\",")
  list(LENGTH rows n)
  if(NOT n EQUAL 1)
    message(FATAL_ERROR "src/formats/boards.def: ${n} BORAM_MCU rows for ${mcu}, want 1")
  endif()
  string(REGEX REPLACE "^BORAM_MCU\\((.*)\\)[ \t]*$" "\\1" fields "${rows}")
  string(REPLACE "\"" "" fields "${fields}")
  string(REPLACE "," ";" fields "${fields}")
  set(values)
  foreach(field IN LISTS fields)
    string(STRIP "${field}" field)
    list(APPEND values "${field}")
  endforeach()
  list(LENGTH values n)
  if(NOT n EQUAL 8)
    message(FATAL_ERROR "src/formats/boards.def: the BORAM_MCU row of ${mcu} has ${n} fields, want 8")
  endif()
  list(GET values 4 flash)
  list(GET values 5 ram)
  list(GET values 6 tag)
  list(GET values 7 sub)
  set(BORAM_MCU_FLASH_LIMIT ${flash} PARENT_SCOPE)
  set(BORAM_MCU_RAM_LIMIT ${ram} PARENT_SCOPE)
  set(BORAM_MCU_BOARD_TAG ${tag} PARENT_SCOPE)
  set(BORAM_MCU_BOARD_SUB "${sub}" PARENT_SCOPE)
endfunction()

# boram_arduino_sketch(NAME SKETCH MCU CPPFLAGS SOURCES files... [DEPENDS files...]
#                      [CHECK args...])
# adds target NAME building ${build}/firmware/NAME/obj/SKETCH.elf: the
# sources staged in ${build}/firmware/NAME with a generated Makefile, built by
# scripts/firmware-build.sh within MCU's budgets (boram_mcu_budget). CHECK: BORAM HEADER PARAMS...
# for the gains-header check of the balancing firmware (HEADER is staged as
# boram_gains.h). Sets NAME_ELF in the caller's scope.
function(boram_arduino_sketch name sketch mcu cppflags)
  cmake_parse_arguments(PARSE_ARGV 4 arg "" "" "SOURCES;DEPENDS;CHECK")
  boram_mcu_budget(${mcu})
  set(board_tag ${BORAM_MCU_BOARD_TAG})
  set(board_sub "${BORAM_MCU_BOARD_SUB}")
  set(flash_limit ${BORAM_MCU_FLASH_LIMIT})
  set(ram_limit ${BORAM_MCU_RAM_LIMIT})
  set(dir ${CMAKE_BINARY_DIR}/firmware/${name})
  set(elf ${dir}/obj/${sketch}.elf)
  set(makefile "ARDUINO_DIR = ${BORAM_ARDUINO_DIR}\nBOARD_TAG = ${board_tag}\n")
  if(board_sub)
    string(APPEND makefile "BOARD_SUB = ${board_sub}\n")
  endif()
  # -DDECIMAL_DIG=17: Debian's avr-gcc 5.4 lacks it for the core's WString.cpp.
  string(APPEND makefile "TARGET = ${sketch}\nOBJDIR = obj\nARDUINO_LIBS =\n"
         "CPPFLAGS += -DDECIMAL_DIG=17 ${cppflags}\n" "CFLAGS += -Wextra -std=gnu99\n"
         "include ${BORAM_ARDUINO_MK}\n")
  file(MAKE_DIRECTORY ${dir})
  file(WRITE ${dir}/Makefile.in ${makefile})
  configure_file(${dir}/Makefile.in ${dir}/Makefile COPYONLY)
  set(stage COMMAND ${CMAKE_COMMAND} -E copy_if_different ${arg_SOURCES} ${dir})
  set(check_args)
  if(arg_CHECK)
    list(GET arg_CHECK 1 header)
    list(APPEND stage COMMAND ${CMAKE_COMMAND} -E copy_if_different ${header}
         ${dir}/boram_gains.h)
    set(check_args ${arg_CHECK})
  endif()
  if(BORAM_FIRMWARE_FROM)
    # The same image from the other build tree (scripts/firmware-copy.sh
    # refuses one older than its sources); its budgets and gains check ran
    # there.
    set(sources ${arg_SOURCES} ${arg_DEPENDS})
    list(FILTER sources INCLUDE REGEX "/")
    add_custom_command(
      OUTPUT ${elf}
      COMMAND ${PROJECT_SOURCE_DIR}/scripts/firmware-copy.sh ${BORAM_FIRMWARE_FROM}/firmware/${name}
              ${dir} ${sketch} ${sources}
      DEPENDS ${sources}
      COMMENT "firmware ${name}: from ${BORAM_FIRMWARE_FROM}"
      VERBATIM)
    add_custom_target(${name} ALL DEPENDS ${elf})
    set(${name}_ELF ${elf} PARENT_SCOPE)
    return()
  endif()
  add_custom_command(
    OUTPUT ${elf}
    ${stage}
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/firmware-build.sh ${dir} ${sketch} ${mcu} ${flash_limit}
            ${ram_limit} ${check_args}
    DEPENDS ${arg_SOURCES} ${arg_DEPENDS} ${dir}/Makefile
    COMMENT "firmware ${name}: ${mcu} (Arduino.mk)"
    VERBATIM)
  add_custom_target(${name} ALL DEPENDS ${elf})
  set(${name}_ELF ${elf} PARENT_SCOPE)
endfunction()
