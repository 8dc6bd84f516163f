#pragma once
// The devices the configuration names, built but not yet connected (the calibrator connects on first use,
// so the daemon starts, and says what is wrong, even when a device is off).

#include "calib/error.hpp"
#include "daemon/calibrator.hpp"
#include "daemon/config.hpp"

namespace handeye {

Result<Devices> make_devices(const DaemonConfig& config);

}  // namespace handeye
