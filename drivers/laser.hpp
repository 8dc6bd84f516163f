#pragma once
// The laser line projector's switch. A new laser driver implements every member:
//   set(on)        switch it, and return once the switch is acknowledged (not yet settled);
//   state()        what the device says it is;
//   settle_time()  how long after a switch before a frame counts (the line's power stabilises).
// Every call has a timeout; a failure comes back as an Error naming the device.

#include <chrono>

#include "core/error.hpp"

namespace handeye {

class Laser {
 public:
  virtual ~Laser() = default;
  virtual Result<void> set(bool on) = 0;
  virtual Result<bool> state() = 0;
  virtual std::chrono::milliseconds settle_time() const = 0;
};

}  // namespace handeye
