#pragma once
// The supervisor of `drivesim launch`: a service manager for a machine without systemd. One
// thread, one poll(2) loop over a signalfd (SIGCHLD, SIGINT, SIGTERM) and one notify socket per
// service. It starts the services of a LaunchSpec in order, each only when the services it
// comes after are up (READY=1 for notify services, started for simple ones), gives each its own
// $NOTIFY_SOCKET (and $WATCHDOG_USEC/$WATCHDOG_PID when it has a watchdog), accepts messages
// only from the service's main pid (NotifyAccess=main), kills a service whose watchdog pings
// stop (SIGABRT, then SIGKILL after its stop timeout, as systemd does), restarts by the policy
// within the start limit, and on SIGINT/SIGTERM stops everything in reverse order (SIGTERM to
// the process group, SIGKILL after the stop timeout). Not rt-safe.

#include <cstdio>
#include <string>

#include "drivesim/launch/launch_file.hpp"

namespace drivesim::launch {

struct SupervisorOptions {
  std::filesystem::path run_dir;  // holds the notify sockets (exists, owned by the caller)
  bool quiet = false;             // state changes only on the launch log, not stdout
};

// Runs until every service has ended for good or a stop signal has stopped them all. Returns 0
// after a clean stop by signal (or when every service ended cleanly), 1 when any service failed
// for good (start limit hit, dependency failed, exited with restart = "no" and a failure).
int supervise(const LaunchSpec& spec, const SupervisorOptions& opt);

}  // namespace drivesim::launch
