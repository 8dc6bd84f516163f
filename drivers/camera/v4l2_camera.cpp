#include "drivers/camera/v4l2_camera.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "drivers/camera/device_buffer.hpp"

namespace handeye {
namespace {

// Y16 frames are copied as they are: the host must read 16-bit pixels the same way round.
static_assert(std::endian::native == std::endian::little, "V4L2 Y16 is little-endian");

struct FormatCode {
  std::uint32_t fourcc;
  const char* name;
};

// Indexed by V4l2Format.
constexpr FormatCode kFormatCodes[] = {{V4L2_PIX_FMT_GREY, "GREY"},
                                       {V4L2_PIX_FMT_Y16, "Y16"},
                                       {V4L2_PIX_FMT_YUYV, "YUYV"},
                                       {V4L2_PIX_FMT_MJPEG, "MJPEG"}};

const FormatCode& code(V4l2Format format) {
  return kFormatCodes[static_cast<int>(format)];
}

// The operator's message for a failed system call: the errors with a known cause say it. A device that is
// not there (or not for us) is unavailable; any other refusal is the device's own error.
std::unexpected<Error> sys_fail(const std::string& device, std::string_view what, int error) {
  switch (error) {
    case ENOENT:
      return fail(ErrorKind::unavailable, fmt::format("camera {}: no such device node", device));
    case EBUSY:
      return fail(ErrorKind::unavailable,
                  fmt::format("camera {}: device is busy (another program has it open)", device));
    case ENODEV:
      return fail(ErrorKind::unavailable, fmt::format("camera {}: device went away (unplugged?)", device));
    default:
      const bool absent = error == ENXIO || error == EACCES || error == EPERM;
      return fail(absent ? ErrorKind::unavailable : ErrorKind::device,
                  fmt::format("camera {}: {}: {}", device, what, std::strerror(error)));
  }
}

// The kernel's fixed-size strings are NUL-terminated; a fake device's need not be.
template <std::size_t N>
std::string text(const std::uint8_t (&s)[N]) {
  const char* c = reinterpret_cast<const char*>(s);
  return std::string(c, strnlen(c, N));
}

}  // namespace

V4l2Camera::V4l2Camera(V4l2CameraConfig config) : config_(std::move(config)) {}

V4l2Camera::~V4l2Camera() {
  close();
}

void V4l2Camera::close() {
  if (fd_ < 0) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  xioctl(VIDIOC_STREAMOFF, &type);  // fails harmlessly when not streaming, or when the device is gone
  for (const Mapping& m : mappings_) config_.io->munmap(m.data, m.length);
  mappings_.clear();
  config_.io->close(fd_);  // frees the device's buffers, now that none is mapped
  fd_ = -1;
}

int V4l2Camera::xioctl(unsigned long request, void* arg) {
  int r;
  do r = config_.io->ioctl(fd_, request, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

std::unexpected<Error> V4l2Camera::stream_failed(std::string_view what, int error) {
  close();
  return sys_fail(config_.device, what, error);
}

Result<void> V4l2Camera::open() {
  close();
  // Non-blocking: VIDIOC_DQBUF then never waits past the grab's timeout, poll() does the waiting.
  fd_ = config_.io->open(config_.device.c_str(), O_RDWR | O_NONBLOCK);
  if (fd_ < 0) return sys_fail(config_.device, "cannot open", errno);
  Result<void> ok = query_capabilities();
  if (ok) ok = set_format();
  if (ok) ok = start_streaming();
  if (!ok) close();
  return ok;
}

Result<void> V4l2Camera::query_capabilities() {
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0)
    return sys_fail(config_.device, "not a V4L2 device (VIDIOC_QUERYCAP)", errno);
  info_ = {text(cap.driver), text(cap.card), text(cap.bus_info), 0, 0};
  // capabilities covers every node of the physical device, device_caps this node (where the driver tells).
  const std::uint32_t caps = cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
    return fail(ErrorKind::device, fmt::format("camera {}: not a video capture device ({}, driver {})",
                                               config_.device, info_.model, info_.vendor));
  if (!(caps & V4L2_CAP_STREAMING))
    return fail(ErrorKind::device,
                fmt::format("camera {}: cannot stream (no V4L2 streaming I/O; {}, driver {})", config_.device,
                            info_.model, info_.vendor));
  return {};
}

Result<void> V4l2Camera::set_format() {
  v4l2_format current{};
  current.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_G_FMT, &current) < 0) return sys_fail(config_.device, "cannot read the format", errno);
  std::vector<const char*> tried;
  for (V4l2Format wanted : config_.formats) {
    tried.push_back(code(wanted).name);
    v4l2_format format = current;
    v4l2_pix_format& pix = format.fmt.pix;
    if (config_.settings.width > 0) pix.width = static_cast<std::uint32_t>(config_.settings.width);
    if (config_.settings.height > 0) pix.height = static_cast<std::uint32_t>(config_.settings.height);
    pix.pixelformat = code(wanted).fourcc;
    pix.field = V4L2_FIELD_NONE;
    pix.bytesperline = 0;  // the driver's choice
    if (xioctl(VIDIOC_S_FMT, &format) < 0) {
      if (errno == EINVAL) continue;  // some drivers refuse a format they lack rather than offer another
      return sys_fail(config_.device, "cannot set the format", errno);
    }
    // A driver answers a format or size it lacks with one it has: what it wrote back is what it streams.
    if (pix.pixelformat != code(wanted).fourcc) continue;
    fourcc_ = pix.pixelformat;
    stride_ = pix.bytesperline;
    info_.width = static_cast<int>(pix.width);
    info_.height = static_cast<int>(pix.height);
    return {};
  }
  return fail(ErrorKind::device, fmt::format("camera {}: the device offers none of the formats {}",
                                             config_.device, fmt::join(tried, ", ")));
}

Result<void> V4l2Camera::start_streaming() {
  v4l2_requestbuffers request{};
  request.count = static_cast<std::uint32_t>(std::max(config_.buffer_count, 0));
  request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  request.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &request) < 0)
    return sys_fail(config_.device, "cannot allocate memory-mapped buffers", errno);
  if (request.count == 0)
    return fail(ErrorKind::device, fmt::format("camera {}: the device gave no buffers", config_.device));
  for (std::uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = i;
    if (xioctl(VIDIOC_QUERYBUF, &buffer) < 0) return sys_fail(config_.device, "cannot query a buffer", errno);
    void* data = config_.io->mmap(buffer.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buffer.m.offset);
    if (data == MAP_FAILED) return sys_fail(config_.device, "cannot map a buffer", errno);
    mappings_.push_back({data, buffer.length});
    if (xioctl(VIDIOC_QBUF, &buffer) < 0) return sys_fail(config_.device, "cannot queue a buffer", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_STREAMON, &type) < 0) return sys_fail(config_.device, "cannot start streaming", errno);
  return {};
}

Result<void> V4l2Camera::set_exposure_us(double exposure_us) {
  if (fd_ < 0) return fail(ErrorKind::unavailable, fmt::format("camera {}: not open", config_.device));
  // Where the device has automatic exposure, the absolute exposure only counts once it is off.
  v4l2_queryctrl automatic{};
  automatic.id = V4L2_CID_EXPOSURE_AUTO;
  if (xioctl(VIDIOC_QUERYCTRL, &automatic) == 0 && !(automatic.flags & V4L2_CTRL_FLAG_DISABLED)) {
    v4l2_control manual{};
    manual.id = V4L2_CID_EXPOSURE_AUTO;
    manual.value = V4L2_EXPOSURE_MANUAL;
    if (xioctl(VIDIOC_S_CTRL, &manual) < 0)
      return sys_fail(config_.device, "cannot turn automatic exposure off", errno);
  }
  return set_control(V4L2_CID_EXPOSURE_ABSOLUTE, "exposure", exposure_us, 100, " us");
}

Result<void> V4l2Camera::set_gain(double gain) {
  if (fd_ < 0) return fail(ErrorKind::unavailable, fmt::format("camera {}: not open", config_.device));
  return set_control(V4L2_CID_GAIN, "gain", gain, 1, "");
}

Result<void> V4l2Camera::set_control(std::uint32_t id, std::string_view name, double value, int unit,
                                     std::string_view unit_name) {
  v4l2_queryctrl query{};
  query.id = id;
  const int r = xioctl(VIDIOC_QUERYCTRL, &query);
  if (r < 0 && errno != EINVAL) return sys_fail(config_.device, fmt::format("cannot query {}", name), errno);
  if (r < 0 || query.flags & V4L2_CTRL_FLAG_DISABLED)
    return fail(ErrorKind::device,
                fmt::format("camera {}: the device has no {} control", config_.device, name));
  const double steps = std::round(value / unit);
  if (!(steps >= query.minimum && steps <= query.maximum))  // NaN too; the value is the configuration's
    return fail(ErrorKind::invalid,
                fmt::format("camera {}: {} {:.10g}{} is outside the device's range {} to {}{}",
                            config_.device, name, value, unit_name, std::int64_t{query.minimum} * unit,
                            std::int64_t{query.maximum} * unit, unit_name));
  v4l2_control control{};
  control.id = id;
  control.value = static_cast<std::int32_t>(steps);
  if (xioctl(VIDIOC_S_CTRL, &control) < 0)
    return sys_fail(config_.device, fmt::format("cannot set {}", name), errno);
  return {};
}

std::optional<cv::Mat> V4l2Camera::image(const Mapping& mapping, std::size_t bytes_used) const {
  const std::size_t size = std::min(bytes_used, mapping.length);
  const int w = info_.width, h = info_.height;
  if (fourcc_ == V4L2_PIX_FMT_GREY || fourcc_ == V4L2_PIX_FMT_Y16) {
    const int type = fourcc_ == V4L2_PIX_FMT_GREY ? CV_8UC1 : CV_16UC1;
    auto view = image_in_buffer(mapping.data, size, w, h, type, stride_);
    if (!view) return std::nullopt;
    return view->clone();
  }
  if (fourcc_ == V4L2_PIX_FMT_YUYV) {  // Y0 U Y1 V: the luma is every other byte
    auto view = image_in_buffer(mapping.data, size, w, h, CV_8UC2, stride_);
    if (!view) return std::nullopt;
    cv::Mat luma;
    cv::extractChannel(*view, luma, 0);
    return luma;
  }
  if (size == 0) return std::nullopt;  // MJPEG
  const cv::Mat jpeg(1, static_cast<int>(size), CV_8UC1, mapping.data);
  cv::Mat decoded = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
  if (decoded.cols != w || decoded.rows != h) return std::nullopt;  // truncated or corrupted
  return decoded;
}

namespace {

// When the driver stamped the buffer, on the monotonic clock (steady_clock on Linux); nullopt when its
// stamps are on another clock or missing.
std::optional<std::chrono::steady_clock::time_point> monotonic_stamp(const v4l2_buffer& b) {
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) return std::nullopt;
  using namespace std::chrono;
  return steady_clock::time_point(seconds(b.timestamp.tv_sec) + microseconds(b.timestamp.tv_usec));
}

}  // namespace

Result<std::optional<Frame>> V4l2Camera::dequeue(std::chrono::steady_clock::time_point since) {
  v4l2_buffer buffer{};
  buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buffer.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_DQBUF, &buffer) < 0) {
    if (errno == EAGAIN) return std::nullopt;  // poll() woke up for nothing after all
    return stream_failed("cannot dequeue a buffer", errno);
  }
  if (buffer.index >= mappings_.size())
    return stream_failed(fmt::format("dequeued buffer {} of {}", buffer.index, mappings_.size()), EINVAL);
  std::optional<Frame> frame;
  const auto stamp = monotonic_stamp(buffer);
  const bool stale = stamp && *stamp < since;
  // V4L2_BUF_FLAG_ERROR: the frame arrived, but corrupted (a USB transfer lost, say).
  if (!stale && !(buffer.flags & V4L2_BUF_FLAG_ERROR))
    if (auto pixels = image(mappings_[buffer.index], buffer.bytesused))
      frame = received_frame(std::move(*pixels), buffer.sequence);
  if (xioctl(VIDIOC_QBUF, &buffer) < 0) return stream_failed("cannot queue a buffer", errno);
  if (stale)
    ++stale_;
  else if (!frame)
    ++incomplete_;
  return frame;
}

Result<Frame> V4l2Camera::grab(std::chrono::milliseconds timeout) {
  if (fd_ < 0) {  // gone earlier (unplugged, a stream error): reopen
    if (auto ok = open(); !ok) return std::unexpected(ok.error());
  }
  const int incomplete_before = incomplete_;
  const auto called = std::chrono::steady_clock::now();
  const auto deadline = called + timeout;
  for (;;) {
    const auto left =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    const auto left_ms = std::clamp<std::int64_t>(left.count(), 0, std::numeric_limits<int>::max());
    const int ready = config_.io->poll(fd_, static_cast<int>(left_ms));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) return stream_failed("poll", errno);
    if (ready == 0)
      return fail(ErrorKind::timeout,
                  fmt::format("camera {}: no frame within {} ms ({} incomplete)", config_.device,
                              timeout.count(), incomplete_ - incomplete_before));
    // V4L2 stamps in microseconds: a frame stamped within the microsecond of the call is not stale.
    auto frame = dequeue(std::chrono::floor<std::chrono::microseconds>(called));
    if (!frame) return std::unexpected(frame.error());
    if (*frame) return std::move(**frame);
  }
}

}  // namespace handeye
