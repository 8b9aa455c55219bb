# drivesim_report: `drivesim summary DIR`, the one-page HTML summary of a run folder
# (docs/report.md), linked into the drivesim CLI (summary_main).
find_package(nlohmann_json 3.10 REQUIRED)
add_library(drivesim_report STATIC src/summary.cpp src/chart.cpp)
target_include_directories(drivesim_report PUBLIC include)
target_link_libraries(drivesim_report PUBLIC drivesim_nonrt_common
                      PRIVATE drivesim_mcap drivesim_latency drivesim_motion_washout drivesim_driver drivesim_config
                              drivesim_version nlohmann_json::nlohmann_json)
