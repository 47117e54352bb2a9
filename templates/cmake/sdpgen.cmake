# sdpgen's CMake module: generate a controller's C from its model file at build time.
#
#   execute_process(COMMAND sdpgen cmake-dir OUTPUT_VARIABLE dir OUTPUT_STRIP_TRAILING_WHITESPACE)
#   list(APPEND CMAKE_MODULE_PATH "${dir}")
#   include(sdpgen)
#   sdpgen_add_controller(fan_controller models/fan.toml)
#   target_link_libraries(firmware PRIVATE fan_controller)
#
# sdpgen_add_controller(TARGET MODEL [REAL double|float|fixed] [OUTPUT_DIRECTORY DIR])
#   Adds the static library TARGET built from NAME.c, which `sdpgen generate`
#   writes at build time into OUTPUT_DIRECTORY (default
#   ${CMAKE_CURRENT_BINARY_DIR}/sdpgen/TARGET); NAME is the model's `name`.
#   Linking TARGET adds OUTPUT_DIRECTORY to the include path (NAME.h) and the
#   maths library. The C is regenerated when the model file, a CSV table file
#   it reads, or the sdpgen command changes; a model that starts reading
#   another table file re-runs the configure step. REAL overrides the model's
#   [codegen] real. Set SDPGEN_EXECUTABLE to use another sdpgen than the one
#   on PATH.
include_guard(GLOBAL)
cmake_minimum_required(VERSION 3.20)

find_program(SDPGEN_EXECUTABLE sdpgen DOC "the sdpgen command")

function(sdpgen_add_controller target model)
    cmake_parse_arguments(PARSE_ARGV 2 SDPGEN "" "REAL;OUTPUT_DIRECTORY" "")
    if(SDPGEN_UNPARSED_ARGUMENTS)
        message(FATAL_ERROR "sdpgen_add_controller: unexpected arguments ${SDPGEN_UNPARSED_ARGUMENTS} (expected TARGET MODEL [REAL TYPE] [OUTPUT_DIRECTORY DIR])")
    endif()
    if(NOT SDPGEN_EXECUTABLE)
        message(FATAL_ERROR "sdpgen_add_controller: the sdpgen command was not found (expected it on PATH, or SDPGEN_EXECUTABLE set)")
    endif()
    get_filename_component(model_file "${model}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
    if(NOT SDPGEN_OUTPUT_DIRECTORY)
        set(SDPGEN_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/sdpgen/${target}")
    endif()
    get_filename_component(output_dir "${SDPGEN_OUTPUT_DIRECTORY}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_BINARY_DIR}")
    set(real_option "")
    if(SDPGEN_REAL)
        set(real_option --real "${SDPGEN_REAL}")
    endif()

    # At configure time: the two files generate writes, then the files it reads (validates the model).
    execute_process(
        COMMAND "${SDPGEN_EXECUTABLE}" generate "${model_file}" -o "${output_dir}" --list-files
        OUTPUT_VARIABLE listed ERROR_VARIABLE problem RESULT_VARIABLE status
        OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_STRIP_TRAILING_WHITESPACE)
    if(NOT status EQUAL 0)
        message(FATAL_ERROR "sdpgen_add_controller(${target}): ${problem}")
    endif()
    string(REPLACE "\n" ";" listed "${listed}")
    list(GET listed 0 header)
    list(GET listed 1 source)
    list(SUBLIST listed 2 -1 inputs)
    # A model file that names another table file must be looked at again.
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${model_file}")

    add_custom_command(
        OUTPUT "${header}" "${source}"
        COMMAND "${SDPGEN_EXECUTABLE}" generate "${model_file}" -o "${output_dir}" ${real_option}
        DEPENDS ${inputs} "${SDPGEN_EXECUTABLE}"
        COMMENT "sdpgen: generating ${source} from ${model}"
        VERBATIM)
    add_library(${target} STATIC "${source}" "${header}")
    target_include_directories(${target} PUBLIC "${output_dir}")
    set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    if(NOT MSVC)
        target_link_libraries(${target} PUBLIC m)
    endif()
endfunction()
