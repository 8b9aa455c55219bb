# Hardware backends (cab serial link, servo-DAQ CAN link, and their simulated twins): see
# drivers/README.md. Each part is wired when its directory exists.
foreach(part protocol serial can)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt AND NOT "drivers/${part}" IN_LIST DRIVESIM_SKIP_PARTS)
    add_subdirectory(${part})
  endif()
endforeach()
