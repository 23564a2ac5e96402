# Build the C examples against an installed aero, found with find_package.
#
#   make install PREFIX=$HOME/.local                  (at the repository root)
#   cmake -S examples_c -B build/examples -DCMAKE_PREFIX_PATH=$HOME/.local
#   cmake --build build/examples
#
# -DAERO_STATIC=ON links aero::aero_static (libaero.a) instead of aero::aero (libaero.so).
cmake_minimum_required(VERSION 3.16)
project(aero_examples LANGUAGES C)

option(AERO_STATIC "link libaero.a instead of libaero.so" OFF)
find_package(aero CONFIG REQUIRED)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

if(AERO_STATIC)
  set(aero_library aero::aero_static)
else()
  set(aero_library aero::aero)
endif()

# Every example is one .c file in this directory.
file(GLOB AERO_EXAMPLES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.c")
foreach(source ${AERO_EXAMPLES})
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(${name} PRIVATE ${aero_library} m)
  # The shared library's directory is kept as the run path (CMake's default for build trees).
endforeach()
