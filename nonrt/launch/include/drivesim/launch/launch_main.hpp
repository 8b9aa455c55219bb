#pragma once
// `drivesim launch`: runs the drivesim services of a launch file without systemd (docs/systemd.md).

namespace drivesim::launch {

// The command's whole main: argv[0] is the command's name ("launch" or "drivesim-launch").
// Exit status: 0 stopped cleanly, 1 a service failed for good, 2 usage or launch-file error.
int launch_main(int argc, char** argv);

}  // namespace drivesim::launch
