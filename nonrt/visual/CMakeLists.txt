# drivesim_visual: the scene model from a scenario and the visual database (OBJ meshes with
# tinyobjloader, TOML manifest through rt/config), the EGL/OpenGL ES 3 renderer into an FBO
# (headless, or presented in an X11 window through EGL_PLATFORM_X11 and libX11),
# PNG (libpng), the telemetry pose reader, transport-delay prediction and frame timing; and the
# drivesim-visual program (docs/visual.md).
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(GLESV2 REQUIRED IMPORTED_TARGET glesv2)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)
pkg_check_modules(X11 REQUIRED IMPORTED_TARGET x11)  # the on-screen output (--display x11)
find_package(tinyobjloader REQUIRED)

# The pure parts: pose prediction, camera maths, timing histogram (no I/O, no GL).
add_library(drivesim_visual_core STATIC src/pose.cpp src/camera.cpp src/histogram.cpp)
target_include_directories(drivesim_visual_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_visual_core PUBLIC drivesim_shm Eigen3::Eigen)

add_library(drivesim_visual STATIC
  src/database.cpp
  src/scene.cpp
  src/image.cpp
  src/telemetry.cpp
  src/renderer.cpp
  src/x11_window.cpp
  src/live.cpp
)
target_include_directories(drivesim_visual PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_visual PUBLIC drivesim_visual_core drivesim_driver drivesim_config
                      drivesim_state_source
                      drivesim_nonrt_common
                      PRIVATE PkgConfig::EGL PkgConfig::GLESV2 PkgConfig::PNG PkgConfig::X11
                      tinyobjloader::tinyobjloader)
include(GNUInstallDirs)
target_compile_definitions(drivesim_visual PRIVATE DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           DRIVESIM_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/drivesim")

add_executable(drivesim-visual app/visual_main.cpp)
target_link_libraries(drivesim-visual PRIVATE drivesim_visual drivesim_version)

install(TARGETS drivesim-visual RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
