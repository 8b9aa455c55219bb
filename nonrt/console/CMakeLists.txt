# drivesim-console: the experiment console (HTTP + WebSocket with Debian's civetweb, JSON with
# nlohmann-json; the page's plotting package uPlot from npm, installed into the build tree).

# Debian's civetweb-config.cmake also names the civetweb server binary (another package), so the
# library is found by hand. Without libcivetweb-dev or nlohmann-json3-dev (scripts/setup
# installs both) the console is left out of the build, with a warning, instead of failing it.
find_path(CIVETWEB_INCLUDE_DIR civetweb.h)
find_library(CIVETWEB_LIBRARY civetweb)
find_package(nlohmann_json 3.10 QUIET)
if(NOT CIVETWEB_INCLUDE_DIR OR NOT CIVETWEB_LIBRARY OR NOT nlohmann_json_FOUND)
  message(WARNING "drivesim-console is not built: it needs Debian's libcivetweb-dev and "
                  "nlohmann-json3-dev (apt-get install libcivetweb-dev nlohmann-json3-dev)")
  return()
endif()
if(NOT TARGET civetweb::civetweb)
  add_library(civetweb::civetweb UNKNOWN IMPORTED)
  set_target_properties(civetweb::civetweb PROPERTIES IMPORTED_LOCATION ${CIVETWEB_LIBRARY}
                        INTERFACE_INCLUDE_DIRECTORIES ${CIVETWEB_INCLUDE_DIR})
endif()

add_library(drivesim_console STATIC src/protocol.cpp src/shm_source.cpp src/dds_source.cpp
            src/operator_mailbox.cpp src/scenarios.cpp src/run_controller.cpp src/server.cpp)
target_include_directories(drivesim_console PUBLIC include)
target_link_libraries(drivesim_console PUBLIC drivesim_nonrt_common drivesim_state_source drivesim_driver drivesim_shm
                      drivesim_version nlohmann_json::nlohmann_json civetweb::civetweb Threads::Threads)

# The page, served from the build tree: the sources copied beside node_modules/ (npm ci).
set(DRIVESIM_CONSOLE_WEB_DIR ${CMAKE_CURRENT_BINARY_DIR}/web)
set(web_files index.html app.js plots.js style.css)
set(web_out)
foreach(f ${web_files})
  add_custom_command(OUTPUT ${DRIVESIM_CONSOLE_WEB_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/web/${f} ${DRIVESIM_CONSOLE_WEB_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/${f} VERBATIM)
  list(APPEND web_out ${DRIVESIM_CONSOLE_WEB_DIR}/${f})
endforeach()
# npm ci: when the registry cannot be reached the build still succeeds, says so, and the page
# says that the plots are unavailable.
add_custom_command(OUTPUT ${DRIVESIM_CONSOLE_WEB_DIR}/npm-ci.stamp
                   COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/web -DDST=${DRIVESIM_CONSOLE_WEB_DIR}
                           -DWHAT=uPlot -DCHECK=node_modules/uplot/dist/uPlot.esm.js
                           -P ${CMAKE_CURRENT_SOURCE_DIR}/npm_ci.cmake
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/package.json ${CMAKE_CURRENT_SOURCE_DIR}/web/package-lock.json
                           ${CMAKE_CURRENT_SOURCE_DIR}/npm_ci.cmake
                   COMMENT "drivesim-console: npm ci (uPlot) into ${DRIVESIM_CONSOLE_WEB_DIR}" VERBATIM)
add_custom_target(drivesim_console_web ALL DEPENDS ${web_out} ${DRIVESIM_CONSOLE_WEB_DIR}/npm-ci.stamp)

add_executable(drivesim-console app/console_main.cpp)
target_link_libraries(drivesim-console PRIVATE drivesim_console drivesim_config)
target_compile_definitions(drivesim-console PRIVATE DRIVESIM_CONSOLE_WEB_DIR="${DRIVESIM_CONSOLE_WEB_DIR}")
add_dependencies(drivesim-console drivesim_console_web)
install(TARGETS drivesim-console RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The installed console finds its page in PREFIX/share/drivesim/console/web when the build tree's
# is gone (the page, and uPlot when npm ci installed it).
install(DIRECTORY ${DRIVESIM_CONSOLE_WEB_DIR}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/drivesim/console/web
        PATTERN npm-ci.stamp EXCLUDE PATTERN package*.json EXCLUDE PATTERN .package-lock.json EXCLUDE)
