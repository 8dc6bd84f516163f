#pragma once
// The system calls the V4L2 driver makes, behind one interface, so that its tests can run it against an
// in-memory fake device (this machine, and CI, have no /dev/video*). The seam only forwards: every V4L2
// decision is in v4l2_camera.cpp. Each call returns what the system call returns; on failure -1
// (MAP_FAILED for mmap) with errno set.

#include <sys/types.h>

#include <cstddef>

namespace handeye {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  // Waits up to timeout_ms for fd to be readable (a filled buffer to dequeue) or in error: poll(2)'s
  // result, 0 when the time ran out.
  virtual int poll(int fd, int timeout_ms) = 0;
};

V4l2Io& system_v4l2_io();  // the real system calls

}  // namespace handeye
