// `drivesim summary` as its own program for the tests, called as `PROGRAM summary ARGS…` and
// passing argv on as the drivesim CLI does: exit codes and messages of the command line.
#include <cstring>
#include <iostream>

#include "drivesim/report/summary.hpp"

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "summary") != 0) {
    std::cerr << "usage: " << argv[0] << " summary DIR [options]\n";
    return 2;
  }
  return drivesim::report::summary_main(argc - 1, argv + 1);
}
