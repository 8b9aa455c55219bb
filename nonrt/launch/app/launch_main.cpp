// drivesim-launch: `drivesim launch` as a program of its own (the same code, for scripts and
// tests; `drivesim launch` calls the same launch_main()).
#include "drivesim/launch/launch_main.hpp"

int main(int argc, char** argv) { return drivesim::launch::launch_main(argc, argv); }
