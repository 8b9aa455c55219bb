cmake_minimum_required(VERSION 3.25)
project(drivesim VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the rig runs optimised code, and so do the benchmarks.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
option(DRIVESIM_WERROR "Treat warnings as errors" OFF)
if(DRIVESIM_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

configure_file(cmake/version.hpp.in ${CMAKE_BINARY_DIR}/generated/drivesim/version.hpp @ONLY)
add_library(drivesim_version INTERFACE)
target_include_directories(drivesim_version INTERFACE ${CMAKE_BINARY_DIR}/generated)

# Parts still being written can be left out of one build tree: -DDRIVESIM_SKIP_PARTS="a;b"
# (source-tree paths such as drivers/can or nonrt/audio; tests follow their part).
set(DRIVESIM_SKIP_PARTS "" CACHE STRING "source directories of staged parts to leave out")
add_subdirectory(shm)
add_subdirectory(rt)
add_subdirectory(nonrt)
add_subdirectory(drivers)
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)

# Installation: programs, the shipped configuration, the systemd units and the docs.
include(GNUInstallDirs)
install(TARGETS drivesim-core drivesim-driver drivesim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/drivesim/config)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The systemd units, drop-ins, sysusers.d, udev and networkd files, prefix substituted.
add_subdirectory(systemd)
