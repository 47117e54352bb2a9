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

# A path CMake passes as a file name as it is: none of ';' (a list), '|', '\\' (a separator to
# CMake) and no ':' past a drive letter (a rule to Make).
set(_SDPGEN_PLAIN_PATH "^([A-Za-z]:)?[^;|\\:]*$")

# VARIABLE: what the custom command depends on for the input PATH, the INDEX-th line of the list:
# the path itself, or when CMake cannot pass it, a symbolic link of a plain name to it in the build
# tree (Make and Ninja look at the file a link names, so an edit of the input still regenerates).
function(_sdpgen_dependency variable target index path)
    if(path MATCHES "${_SDPGEN_PLAIN_PATH}")
        set(${variable} "${path}" PARENT_SCOPE)
        return()
    endif()
    set(link "${CMAKE_CURRENT_BINARY_DIR}/CMakeFiles/${target}.sdpgen/input-${index}")
    get_filename_component(folder "${link}" DIRECTORY)
    file(MAKE_DIRECTORY "${folder}")
    file(CREATE_LINK "${path}" "${link}" RESULT failed COPY_ON_ERROR SYMBOLIC)
    if(failed)
        message(FATAL_ERROR "sdpgen_add_controller(${target}): cannot depend on the input ${path} (expected a symbolic link or a copy in ${folder}, got: ${failed})")
    endif()
    set(${variable} "${link}" PARENT_SCOPE)
endfunction()

# The header and the source are outputs of a rule: their folder must be a path CMake can pass.
function(_sdpgen_check_output target path)
    if(NOT path MATCHES "${_SDPGEN_PLAIN_PATH}")
        message(FATAL_ERROR "sdpgen_add_controller(${target}): cannot generate ${path} (expected an OUTPUT_DIRECTORY without ';', '|', '\\' or ':' in its path)")
    endif()
endfunction()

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
        ERROR_STRIP_TRAILING_WHITESPACE)
    if(NOT status EQUAL 0)
        message(FATAL_ERROR "sdpgen_add_controller(${target}): ${problem}")
    endif()
    # A model file that names another table file must be looked at again.
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${model_file}")

    # One path per line, read line by line and never as a CMake list: a path may hold ';', '[' or ']'.
    set(index 0)
    while(NOT listed STREQUAL "")
        string(FIND "${listed}" "\n" end)
        if(end EQUAL -1)
            message(FATAL_ERROR "sdpgen_add_controller(${target}): sdpgen generate --list-files: the last line does not end (expected one path per line)")
        endif()
        string(SUBSTRING "${listed}" 0 ${end} path)
        math(EXPR end "${end} + 1")
        string(SUBSTRING "${listed}" ${end} -1 listed)
        if(index LESS 2)
            _sdpgen_check_output("${target}" "${path}")
            if(index EQUAL 0)
                set(header "${path}")
            else()
                set(source "${path}")
                add_custom_command(
                    OUTPUT "${header}" "${source}"
                    COMMAND "${SDPGEN_EXECUTABLE}" generate "${model_file}" -o "${output_dir}" ${real_option}
                    DEPENDS "${SDPGEN_EXECUTABLE}"
                    COMMENT "sdpgen: generating ${source} from ${model}"
                    VERBATIM)
            endif()
        else()
            _sdpgen_dependency(dependency "${target}" ${index} "${path}")
            add_custom_command(OUTPUT "${header}" APPEND DEPENDS "${dependency}")
        endif()
        math(EXPR index "${index} + 1")
    endwhile()
    if(index LESS 3)
        message(FATAL_ERROR "sdpgen_add_controller(${target}): sdpgen generate --list-files: expected the header, the source and the model file, got ${index} lines")
    endif()
    add_library(${target} STATIC "${source}" "${header}")
    target_include_directories(${target} PUBLIC "${output_dir}")
    set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    if(NOT MSVC)
        target_link_libraries(${target} PUBLIC m)
    endif()
endfunction()
