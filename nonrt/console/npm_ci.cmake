# npm ci of SRC/package.json + package-lock.json into DST (cmake -P). Never fails the build: when
# npm is missing or the registry cannot be reached it says so, and the caller's CHECK file is
# then absent (the console's page says the plots are unavailable; the browser test skips).
file(MAKE_DIRECTORY ${DST})
file(COPY ${SRC}/package.json ${SRC}/package-lock.json DESTINATION ${DST})
find_program(NPM npm)
set(ok FALSE)
if(NPM)
  execute_process(COMMAND ${NPM} ci --no-audit --no-fund --ignore-scripts --fetch-retries=1
                          --fetch-timeout=30000
                  WORKING_DIRECTORY ${DST} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err
                  TIMEOUT 300)
  if(rc EQUAL 0 AND EXISTS ${DST}/${CHECK})
    set(ok TRUE)
  endif()
endif()
if(ok)
  message(STATUS "npm ci: ${WHAT} installed into ${DST}/node_modules")
else()
  file(REMOVE_RECURSE ${DST}/node_modules)
  if(NOT NPM)
    set(why "npm is not installed")
  else()
    # The first line npm said is the reason (its whole report is long).
    string(STRIP "${err}" err)
    string(REGEX REPLACE "\n.*" "" err "${err}")
    set(why "npm ci failed (${rc}): ${err}")
  endif()
  message(WARNING "npm ci: ${WHAT} NOT installed into ${DST}: ${why}. The build goes on without it "
                  "(to try again: delete ${DST}/npm-ci.stamp and build).")
endif()
file(WRITE ${DST}/npm-ci.stamp "${ok}\n")
