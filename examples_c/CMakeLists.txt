# Build the C examples against the aero library with CMake.
#
#   cargo build --release                     (at the repository root)
#   cmake -S examples_c -B build/examples && cmake --build build/examples
#
# -DAERO_ROOT=<repo> and -DAERO_LIB_DIR=<dir with libaero.so/.a> locate the library;
# -DAERO_STATIC=ON links libaero.a instead of libaero.so.
cmake_minimum_required(VERSION 3.16)
project(aero_examples LANGUAGES C)

set(AERO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." CACHE PATH "aero repository root")
set(AERO_LIB_DIR "${AERO_ROOT}/target/release" CACHE PATH "directory of libaero.so / libaero.a")
option(AERO_STATIC "link libaero.a instead of libaero.so" OFF)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
find_package(Threads REQUIRED)

if(AERO_STATIC)
  add_library(aero STATIC IMPORTED)
  set_target_properties(aero PROPERTIES
    IMPORTED_LOCATION "${AERO_LIB_DIR}/libaero.a"
    INTERFACE_LINK_LIBRARIES "Threads::Threads;${CMAKE_DL_LIBS};m")
else()
  add_library(aero SHARED IMPORTED)
  set_target_properties(aero PROPERTIES
    IMPORTED_LOCATION "${AERO_LIB_DIR}/libaero.so"
    INTERFACE_LINK_LIBRARIES "Threads::Threads;m")
endif()
set_target_properties(aero PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "${AERO_ROOT}/include")

# Every example is one .c file in this directory.
file(GLOB AERO_EXAMPLES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.c")
foreach(source ${AERO_EXAMPLES})
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(${name} PRIVATE aero)
  # The shared library's directory is kept as the run path (CMake's default for build trees).
endforeach()
