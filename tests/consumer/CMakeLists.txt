# A consumer project of an installed aero, found with find_package:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<aero prefix> && cmake --build build
# builds consumer_shared (aero::aero) and consumer_static (aero::aero_static).
# -DAERO_WANT=<version> asks find_package for that version.
cmake_minimum_required(VERSION 3.16)
project(aero_consumer LANGUAGES C)

find_package(aero ${AERO_WANT} CONFIG REQUIRED)

add_executable(consumer_shared consumer.c)
target_link_libraries(consumer_shared PRIVATE aero::aero)

add_executable(consumer_static consumer.c)
target_link_libraries(consumer_static PRIVATE aero::aero_static)
