#pragma once
#include <iostream>
#include <string>

namespace drivesim::cli {

inline int usage_error(const std::string& cmd, const std::string& msg) {
  std::cerr << "drivesim " << cmd << ": " << msg << "\n(see drivesim " << cmd << " --help)\n";
  return 2;
}

int record_main(int argc, char** argv);
int status_main(int argc, char** argv);
int plot_main(int argc, char** argv);
int vehicle_info_main(int argc, char** argv);
int offline_main(int argc, char** argv);

}  // namespace drivesim::cli
