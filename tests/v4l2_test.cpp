// The V4L2 driver against an in-memory fake device behind its system-call seam (this machine has no
// /dev/video*): the fake answers the ioctls a UVC camera answers, hands out real memory for each buffer,
// fills the buffers it is given with a known pattern, and counts what the driver opened and mapped.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "drivers/camera/v4l2_camera.hpp"

namespace handeye {
namespace {

using namespace std::chrono_literals;

constexpr int kFd = 7;
constexpr off_t kPage = 4096;

// The known pattern: pixel (x, y) of the frame with sequence number `seq`. The 16-bit one has both bytes
// busy, so that byte order shows.
std::uint8_t pattern8(int x, int y, std::uint32_t seq) {
  return static_cast<std::uint8_t>((x + 2 * y + 3 * seq) % 256);
}
std::uint16_t pattern16(int x, int y, std::uint32_t seq) {
  return static_cast<std::uint16_t>((x * 301 + y * 7 + seq * 1000) % 65536);
}

cv::Mat expected8(int width, int height, std::uint32_t seq) {
  cv::Mat m(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) m.at<std::uint8_t>(y, x) = pattern8(x, y, seq);
  return m;
}

cv::Mat expected16(int width, int height, std::uint32_t seq) {
  cv::Mat m(height, width, CV_16UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) m.at<std::uint16_t>(y, x) = pattern16(x, y, seq);
  return m;
}

int fail_with(int error) {
  errno = error;
  return -1;
}

struct Control {
  std::int32_t minimum, maximum, value;
};

// One frame the device will capture into the next queued buffer.
struct Arrival {
  std::uint32_t flags = 0;   // V4L2_BUF_FLAG_ERROR: corrupted in transfer
  bool short_frame = false;  // bytesused half the image
  bool stale = false;        // stamped a second ago: exposed before the grab was asked for
};

class FakeDevice : public V4l2Io {
 public:
  // What the device is.
  std::string path = "/dev/video0";
  int open_errno = 0;   // open() fails with it
  int s_fmt_errno = 0;  // VIDIOC_S_FMT fails with it
  std::uint32_t caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
  // What it streams; VIDIOC_S_FMT answers any other format with the first of these.
  std::vector<std::uint32_t> formats = {V4L2_PIX_FMT_GREY};
  std::optional<cv::Size> fixed_size;  // the only size it has, whatever is asked for
  std::uint32_t row_padding = 0;       // bytes after each row
  std::map<std::uint32_t, Control> controls = {
      {V4L2_CID_EXPOSURE_AUTO, {0, 3, V4L2_EXPOSURE_APERTURE_PRIORITY}},
      {V4L2_CID_EXPOSURE_ABSOLUTE, {1, 10000, 100}},
      {V4L2_CID_GAIN, {0, 100, 0}}};

  // What happens.
  std::deque<Arrival> arrivals;
  bool unplugged = false;
  int interrupted_polls = 0;  // poll() fails with EINTR this many times
  int spurious_wakeups = 0;   // poll() says readable, VIDIOC_DQBUF then says EAGAIN

  // What the driver did.
  int opens = 0, closes = 0, mapped = 0, bad_unmaps = 0;
  std::vector<std::uint32_t> requested_formats;
  int last_poll_timeout_ms = -1;

  void frames(int n) { arrivals.insert(arrivals.end(), n, Arrival{}); }
  bool open_now() const { return fd_ >= 0; }

  int open(const char* p, int flags) override {
    if (unplugged || p != path) return fail_with(ENOENT);
    if (open_errno) return fail_with(open_errno);
    if (fd_ >= 0) return fail_with(EBUSY);  // one program at a time: the driver must close before reopening
    EXPECT_TRUE(flags & O_NONBLOCK);
    ++opens;
    return fd_ = kFd;
  }

  int close(int fd) override {
    if (fd != fd_) return fail_with(EBADF);
    ++closes;
    fd_ = -1;
    streaming_ = false;
    release_unmapped();
    return 0;
  }

  void* mmap(std::size_t length, int, int flags, int fd, off_t offset) override {
    const std::size_t i = static_cast<std::size_t>(offset / kPage);
    if (fd != fd_ || !(flags & MAP_SHARED) || i >= buffers_.size() || buffers_[i].mapped ||
        length != buffers_[i].memory.size()) {
      errno = EINVAL;
      return MAP_FAILED;
    }
    buffers_[i].mapped = true;
    ++mapped;
    return buffers_[i].memory.data();
  }

  int munmap(void* addr, std::size_t length) override {
    for (Buffer& b : buffers_)
      if (b.mapped && b.memory.data() == addr && b.memory.size() == length) {
        b.mapped = false;
        --mapped;
        release_unmapped();
        return 0;
      }
    ++bad_unmaps;
    return fail_with(EINVAL);
  }

  int poll(int fd, int timeout_ms) override {
    last_poll_timeout_ms = timeout_ms;
    if (fd != fd_) return fail_with(EBADF);
    if (interrupted_polls > 0) {
      --interrupted_polls;
      return fail_with(EINTR);
    }
    const bool ready = streaming_ && !arrivals.empty() && !queue_.empty();
    return unplugged || spurious_wakeups > 0 || ready ? 1 : 0;  // an unplugged device polls as in error
  }

  int ioctl(int fd, unsigned long request, void* arg) override {
    if (fd != fd_) return fail_with(EBADF);
    if (unplugged) return fail_with(ENODEV);
    switch (request) {
      case VIDIOC_QUERYCAP:
        return querycap(*static_cast<v4l2_capability*>(arg));
      case VIDIOC_G_FMT:
        return g_fmt(*static_cast<v4l2_format*>(arg));
      case VIDIOC_S_FMT:
        return s_fmt(*static_cast<v4l2_format*>(arg));
      case VIDIOC_REQBUFS:
        return reqbufs(*static_cast<v4l2_requestbuffers*>(arg));
      case VIDIOC_QUERYBUF:
        return querybuf(*static_cast<v4l2_buffer*>(arg));
      case VIDIOC_QBUF:
        return qbuf(*static_cast<v4l2_buffer*>(arg));
      case VIDIOC_DQBUF:
        return dqbuf(*static_cast<v4l2_buffer*>(arg));
      case VIDIOC_STREAMON:
        return streaming_ = true, 0;
      case VIDIOC_STREAMOFF:
        return streamoff();
      case VIDIOC_QUERYCTRL:
        return queryctrl(*static_cast<v4l2_queryctrl*>(arg));
      case VIDIOC_G_CTRL:
        return g_ctrl(*static_cast<v4l2_control*>(arg));
      case VIDIOC_S_CTRL:
        return s_ctrl(*static_cast<v4l2_control*>(arg));
      default:
        return fail_with(ENOTTY);
    }
  }

 private:
  struct Buffer {
    std::vector<unsigned char> memory;
    bool mapped = false, queued = false;
  };

  // As the kernel does, the buffers go once the node is closed and the last of them unmapped.
  void release_unmapped() {
    if (fd_ < 0 && std::ranges::none_of(buffers_, &Buffer::mapped)) buffers_.clear();
  }

  int querycap(v4l2_capability& cap) {
    std::strncpy(reinterpret_cast<char*>(cap.driver), "fakecam", sizeof cap.driver);
    std::strncpy(reinterpret_cast<char*>(cap.card), "Fake Camera", sizeof cap.card);
    std::strncpy(reinterpret_cast<char*>(cap.bus_info), "usb-0000:00:14.0-1", sizeof cap.bus_info);
    cap.capabilities = caps | V4L2_CAP_DEVICE_CAPS;
    cap.device_caps = caps;
    return 0;
  }

  int g_fmt(v4l2_format& f) {
    if (f.type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail_with(EINVAL);
    f.fmt.pix = pix_;
    return 0;
  }

  int s_fmt(v4l2_format& f) {
    if (s_fmt_errno) return fail_with(s_fmt_errno);
    if (f.type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail_with(EINVAL);
    if (streaming_ || !buffers_.empty()) return fail_with(EBUSY);
    v4l2_pix_format& p = f.fmt.pix;
    requested_formats.push_back(p.pixelformat);
    if (std::ranges::find(formats, p.pixelformat) == formats.end()) p.pixelformat = formats.front();
    if (fixed_size) {
      p.width = static_cast<std::uint32_t>(fixed_size->width);
      p.height = static_cast<std::uint32_t>(fixed_size->height);
    }
    const std::uint32_t bpp = p.pixelformat == V4L2_PIX_FMT_GREY ? 1 : 2;
    p.bytesperline = p.pixelformat == V4L2_PIX_FMT_MJPEG ? 0 : p.width * bpp + row_padding;
    p.sizeimage = p.pixelformat == V4L2_PIX_FMT_MJPEG ? p.width * p.height * 2 : p.bytesperline * p.height;
    p.field = V4L2_FIELD_NONE;
    pix_ = p;
    return 0;
  }

  int reqbufs(v4l2_requestbuffers& r) {
    if (r.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r.memory != V4L2_MEMORY_MMAP) return fail_with(EINVAL);
    for (const Buffer& b : buffers_)
      if (b.mapped) return fail_with(EBUSY);  // the driver left a mapping of the last time
    if (streaming_) return fail_with(EBUSY);
    r.count = std::min<std::uint32_t>(r.count, 8);
    buffers_.assign(r.count, Buffer{std::vector<unsigned char>(pix_.sizeimage), false, false});
    queue_.clear();
    return 0;
  }

  int querybuf(v4l2_buffer& b) {
    if (b.index >= buffers_.size()) return fail_with(EINVAL);
    b.length = static_cast<std::uint32_t>(buffers_[b.index].memory.size());
    b.m.offset = static_cast<std::uint32_t>(b.index * kPage);
    return 0;
  }

  int qbuf(v4l2_buffer& b) {
    if (b.index >= buffers_.size() || buffers_[b.index].queued) return fail_with(EINVAL);
    buffers_[b.index].queued = true;
    queue_.push_back(b.index);
    return 0;
  }

  int dqbuf(v4l2_buffer& b) {
    if (spurious_wakeups > 0) {
      --spurious_wakeups;
      return fail_with(EAGAIN);
    }
    if (!streaming_) return fail_with(EINVAL);
    if (arrivals.empty() || queue_.empty()) return fail_with(EAGAIN);
    const Arrival a = arrivals.front();
    arrivals.pop_front();
    b.index = queue_.front();
    queue_.pop_front();
    Buffer& buffer = buffers_[b.index];
    buffer.queued = false;
    b.bytesused = fill(buffer.memory, sequence_);
    if (a.short_frame) b.bytesused /= 2;
    b.flags = a.flags | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    const auto stamp =
        std::chrono::steady_clock::now() - (a.stale ? std::chrono::seconds(1) : std::chrono::seconds(0));
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(stamp.time_since_epoch()).count();
    b.timestamp.tv_sec = us / 1000000;
    b.timestamp.tv_usec = us % 1000000;
    b.sequence = sequence_++;
    return 0;
  }

  int streamoff() {
    streaming_ = false;
    queue_.clear();
    for (Buffer& b : buffers_) b.queued = false;
    return 0;
  }

  // Captures frame `seq` into `memory`; returns the bytes used.
  std::uint32_t fill(std::vector<unsigned char>& memory, std::uint32_t seq) const {
    const int w = static_cast<int>(pix_.width), h = static_cast<int>(pix_.height);
    if (pix_.pixelformat == V4L2_PIX_FMT_MJPEG) {
      cv::Mat colour;
      cv::cvtColor(expected8(w, h, seq), colour, cv::COLOR_GRAY2BGR);  // cameras send colour JPEG
      std::vector<unsigned char> jpeg;
      cv::imencode(".jpg", colour, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
      EXPECT_LE(jpeg.size(), memory.size());
      std::ranges::copy(jpeg, memory.begin());
      return static_cast<std::uint32_t>(jpeg.size());
    }
    for (int y = 0; y < h; ++y) {
      unsigned char* row = memory.data() + static_cast<std::size_t>(y) * pix_.bytesperline;
      for (int x = 0; x < w; ++x) {
        if (pix_.pixelformat == V4L2_PIX_FMT_GREY) {
          row[x] = pattern8(x, y, seq);
        } else if (pix_.pixelformat == V4L2_PIX_FMT_Y16) {
          const std::uint16_t v = pattern16(x, y, seq);
          row[2 * x] = static_cast<unsigned char>(v & 0xff);  // little-endian
          row[2 * x + 1] = static_cast<unsigned char>(v >> 8);
        } else {  // YUYV: Y0 U Y1 V, chroma that is neither the luma nor zero
          row[2 * x] = pattern8(x, y, seq);
          row[2 * x + 1] = x % 2 == 0 ? 0x11 : 0xee;
        }
      }
      std::fill(row + pix_.width * (pix_.pixelformat == V4L2_PIX_FMT_GREY ? 1 : 2), row + pix_.bytesperline,
                0x55);
    }
    return pix_.sizeimage;
  }

  int queryctrl(v4l2_queryctrl& q) {
    auto it = controls.find(q.id);
    if (it == controls.end()) return fail_with(EINVAL);
    q.type = q.id == V4L2_CID_EXPOSURE_AUTO ? V4L2_CTRL_TYPE_MENU : V4L2_CTRL_TYPE_INTEGER;
    q.minimum = it->second.minimum;
    q.maximum = it->second.maximum;
    q.step = 1;
    q.flags = 0;
    return 0;
  }

  int g_ctrl(v4l2_control& c) {
    auto it = controls.find(c.id);
    if (it == controls.end()) return fail_with(EINVAL);
    c.value = it->second.value;
    return 0;
  }

  int s_ctrl(v4l2_control& c) {
    auto it = controls.find(c.id);
    if (it == controls.end()) return fail_with(EINVAL);
    if (c.value < it->second.minimum || c.value > it->second.maximum) return fail_with(ERANGE);
    it->second.value = c.value;
    return 0;
  }

  int fd_ = -1;
  bool streaming_ = false;
  v4l2_pix_format pix_{.width = 64,
                       .height = 48,
                       .pixelformat = V4L2_PIX_FMT_YUYV,
                       .field = V4L2_FIELD_NONE,
                       .bytesperline = 128,
                       .sizeimage = 128 * 48,
                       .colorspace = V4L2_COLORSPACE_SRGB,
                       .priv = 0,
                       .flags = 0,
                       .ycbcr_enc = 0,
                       .quantization = 0,
                       .xfer_func = 0};
  std::vector<Buffer> buffers_;
  std::deque<std::uint32_t> queue_;  // queued buffers, in the order the device fills them
  std::uint32_t sequence_ = 0;
};

V4l2CameraConfig config_for(FakeDevice& device, int width = 32, int height = 24) {
  V4l2CameraConfig c;
  c.device = device.path;
  c.settings.width = width;
  c.settings.height = height;
  c.io = &device;
  return c;
}

int controlled(FakeDevice& device, std::uint32_t id) {
  v4l2_control c{};
  c.id = id;
  EXPECT_EQ(device.ioctl(kFd, VIDIOC_G_CTRL, &c), 0);
  return c.value;
}

TEST(V4l2Camera, GreyFramesComeOutAsTheDeviceFilledThem) {
  FakeDevice device;
  device.row_padding = 8;  // rows further apart than their pixels
  V4l2Camera camera(config_for(device));
  auto opened = camera.open();
  ASSERT_TRUE(opened) << opened.error().message;
  EXPECT_EQ(camera.info().vendor, "fakecam");
  EXPECT_EQ(camera.info().model, "Fake Camera");
  EXPECT_EQ(camera.info().serial, "usb-0000:00:14.0-1");
  EXPECT_EQ(camera.info().width, 32);
  EXPECT_EQ(camera.info().height, 24);
  device.frames(2);
  for (std::uint32_t seq = 0; seq < 2; ++seq) {
    auto frame = camera.grab(100ms);
    ASSERT_TRUE(frame) << frame.error().message;
    EXPECT_EQ(frame->format, PixelFormat::mono8);
    EXPECT_EQ(frame->frame_id, seq);
    ASSERT_EQ(frame->image.type(), CV_8UC1);
    ASSERT_EQ(frame->image.size(), cv::Size(32, 24));
    EXPECT_EQ(frame->image.at<std::uint8_t>(1, 3), 5 + 3 * seq);  // worked by hand: 3 + 2 * 1 + 3 * seq
    EXPECT_EQ(cv::norm(frame->image, expected8(32, 24, seq), cv::NORM_INF), 0.0);
  }
}

TEST(V4l2Camera, Y16FramesAreLittleEndianMono16) {
  FakeDevice device;
  device.formats = {V4L2_PIX_FMT_Y16};
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.frames(1);
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->format, PixelFormat::mono16);
  ASSERT_EQ(frame->image.type(), CV_16UC1);
  EXPECT_EQ(frame->image.at<std::uint16_t>(2, 5), 5 * 301 + 2 * 7);  // 0x05ef: both bytes non-zero
  EXPECT_EQ(cv::norm(frame->image, expected16(32, 24, 0), cv::NORM_INF), 0.0);
}

TEST(V4l2Camera, YuyvFramesGiveTheirLuma) {
  FakeDevice device;
  device.formats = {V4L2_PIX_FMT_YUYV};
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  // The device said no to GREY and Y16 by offering YUYV instead.
  EXPECT_EQ(device.requested_formats,
            (std::vector<std::uint32_t>{V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV}));
  device.frames(1);
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->format, PixelFormat::mono8);
  EXPECT_EQ(cv::norm(frame->image, expected8(32, 24, 0), cv::NORM_INF), 0.0);
}

TEST(V4l2Camera, MjpegFramesAreDecodedToGrey) {
  FakeDevice device;
  device.formats = {V4L2_PIX_FMT_MJPEG};
  V4l2Camera camera(config_for(device, 64, 48));
  ASSERT_TRUE(camera.open());
  device.frames(1);
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->format, PixelFormat::mono8);
  ASSERT_EQ(frame->image.size(), cv::Size(64, 48));
  // JPEG is lossy, and the pattern's wrap from 255 to 0 is its worst case: close on average.
  cv::Mat difference;
  cv::absdiff(frame->image, expected8(64, 48, 0), difference);
  EXPECT_LT(cv::mean(difference)[0], 2.0);
}

TEST(V4l2Camera, HonoursTheSizeTheDeviceChose) {
  FakeDevice device;
  device.fixed_size = cv::Size(40, 30);
  V4l2Camera camera(config_for(device, 640, 480));
  ASSERT_TRUE(camera.open());
  EXPECT_EQ(camera.info().width, 40);
  EXPECT_EQ(camera.info().height, 30);
  device.frames(1);
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(cv::norm(frame->image, expected8(40, 30, 0), cv::NORM_INF), 0.0);
}

TEST(V4l2Camera, KeepsTheDevicesSizeWhenNoneIsAskedFor) {
  FakeDevice device;
  V4l2Camera camera(config_for(device, 0, 0));
  ASSERT_TRUE(camera.open());
  EXPECT_EQ(camera.info().width, 64);  // the fake's size before anyone set it
  EXPECT_EQ(camera.info().height, 48);
}

void expect_open_fails(FakeDevice& device, const std::string& message) {
  V4l2Camera camera(config_for(device));
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, message);
  EXPECT_FALSE(device.open_now());
  EXPECT_EQ(device.mapped, 0);
}

TEST(V4l2Camera, MissingNodeSaysSo) {
  FakeDevice device;
  device.path = "/dev/video1";
  V4l2CameraConfig c = config_for(device);
  c.device = "/dev/video0";
  V4l2Camera camera(c);
  auto r = camera.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "camera /dev/video0: no such device node");
  EXPECT_EQ(r.error().kind, ErrorKind::unavailable);
}

TEST(V4l2Camera, BusyNodeSaysSo) {
  FakeDevice device;
  device.open_errno = EBUSY;
  expect_open_fails(device, "camera /dev/video0: device is busy (another program has it open)");
  // Most drivers let a second program open the node, and refuse it the format while the first streams.
  device.open_errno = 0;
  device.s_fmt_errno = EBUSY;
  expect_open_fails(device, "camera /dev/video0: device is busy (another program has it open)");
}

TEST(V4l2Camera, NonCaptureDevicesAreRefused) {
  FakeDevice device;
  device.caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
  expect_open_fails(device, "camera /dev/video0: not a video capture device (Fake Camera, driver fakecam)");
  device.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
  expect_open_fails(device,
                    "camera /dev/video0: cannot stream (no V4L2 streaming I/O; Fake Camera, driver fakecam)");
}

TEST(V4l2Camera, DevicesWithNoMonoFormatAreRefused) {
  FakeDevice device;
  device.formats = {V4L2_PIX_FMT_RGB24};
  expect_open_fails(device,
                    "camera /dev/video0: the device offers none of the formats GREY, Y16, YUYV, MJPEG");
}

TEST(V4l2Camera, CorruptedAndShortFramesAreSkipped) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.arrivals = {{V4L2_BUF_FLAG_ERROR, false, false}, {0, true, false}, {0, false, false}};
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->frame_id, 2u);
  EXPECT_EQ(cv::norm(frame->image, expected8(32, 24, 2), cv::NORM_INF), 0.0);
  EXPECT_EQ(camera.incomplete_frames(), 2);
  // The skipped buffers went back to the device: all four still take frames.
  device.frames(4);
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(camera.grab(100ms));
}

TEST(V4l2Camera, FramesExposedBeforeTheGrabAreDropped) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.arrivals = {{0, false, true}, {0, false, true}, {0, false, false}};  // two queued before the call
  auto frame = camera.grab(1000ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->frame_id, 2u);
  EXPECT_EQ(cv::norm(frame->image, expected8(32, 24, 2), cv::NORM_INF), 0.0);
  EXPECT_EQ(camera.stale_frames(), 2);
  EXPECT_EQ(camera.incomplete_frames(), 0);
}

TEST(V4l2Camera, TimesOutWhenNoFrameComes) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.arrivals = {{V4L2_BUF_FLAG_ERROR, false, false}};
  auto frame = camera.grab(50ms);
  ASSERT_FALSE(frame);
  EXPECT_EQ(frame.error().message, "camera /dev/video0: no frame within 50 ms (1 incomplete)");
  EXPECT_EQ(frame.error().kind, ErrorKind::timeout);
  EXPECT_GE(device.last_poll_timeout_ms, 0);
  EXPECT_LE(device.last_poll_timeout_ms, 50);
}

TEST(V4l2Camera, InterruptedPollsAndSpuriousWakeupsAreWaitedThrough) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.interrupted_polls = 2;
  device.spurious_wakeups = 2;
  device.frames(1);
  auto frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(device.interrupted_polls, 0);
  EXPECT_EQ(device.spurious_wakeups, 0);
  EXPECT_EQ(camera.incomplete_frames(), 0);
}

TEST(V4l2Camera, ExposureReachesTheControlIn100usUnits) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  EXPECT_FALSE(camera.set_exposure_us(2000.0));  // not open yet
  ASSERT_TRUE(camera.open());
  auto r = camera.set_exposure_us(2500.0);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(controlled(device, V4L2_CID_EXPOSURE_ABSOLUTE), 25);
  EXPECT_EQ(controlled(device, V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  r = camera.set_exposure_us(2e6);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "camera /dev/video0: exposure 2000000 us is outside the device's range 100 to 1000000 us");
  EXPECT_EQ(controlled(device, V4L2_CID_EXPOSURE_ABSOLUTE), 25);
}

TEST(V4l2Camera, DeviceWithoutExposureSaysSo) {
  FakeDevice device;
  device.controls.erase(V4L2_CID_EXPOSURE_AUTO);
  device.controls.erase(V4L2_CID_EXPOSURE_ABSOLUTE);
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  auto r = camera.set_exposure_us(2000.0);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "camera /dev/video0: the device has no exposure control");
}

TEST(V4l2Camera, GainIsCheckedAgainstTheDevicesRange) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  ASSERT_TRUE(camera.set_gain(42.0));
  EXPECT_EQ(controlled(device, V4L2_CID_GAIN), 42);
  auto r = camera.set_gain(101.0);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "camera /dev/video0: gain 101 is outside the device's range 0 to 100");
  EXPECT_EQ(controlled(device, V4L2_CID_GAIN), 42);
  device.controls.erase(V4L2_CID_GAIN);
  r = camera.set_gain(1.0);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "camera /dev/video0: the device has no gain control");
}

TEST(V4l2Camera, UnpluggedThenReopened) {
  FakeDevice device;
  V4l2Camera camera(config_for(device));
  ASSERT_TRUE(camera.open());
  device.frames(1);
  ASSERT_TRUE(camera.grab(100ms));
  device.unplugged = true;
  auto frame = camera.grab(100ms);
  ASSERT_FALSE(frame);
  EXPECT_EQ(frame.error().message, "camera /dev/video0: device went away (unplugged?)");
  EXPECT_EQ(frame.error().kind, ErrorKind::unavailable);
  EXPECT_FALSE(device.open_now());
  EXPECT_EQ(device.mapped, 0);
  frame = camera.grab(100ms);  // still unplugged: the node is gone
  ASSERT_FALSE(frame);
  EXPECT_EQ(frame.error().message, "camera /dev/video0: no such device node");
  device.unplugged = false;
  device.frames(1);
  frame = camera.grab(100ms);
  ASSERT_TRUE(frame) << frame.error().message;
  EXPECT_EQ(frame->frame_id, 1u);
  EXPECT_EQ(cv::norm(frame->image, expected8(32, 24, 1), cv::NORM_INF), 0.0);
  EXPECT_EQ(device.opens, 2);
}

TEST(V4l2Camera, ReleasesEverythingOnReopenAndDestruction) {
  FakeDevice device;
  {
    V4l2Camera camera(config_for(device));
    ASSERT_TRUE(camera.open());
    EXPECT_EQ(device.mapped, 4);
    auto reopened = camera.open();  // the fake refuses a second open and a new REQBUFS while mapped
    ASSERT_TRUE(reopened) << reopened.error().message;
    EXPECT_EQ(device.mapped, 4);
    EXPECT_EQ(device.closes, 1);
  }
  EXPECT_EQ(device.mapped, 0);
  EXPECT_EQ(device.bad_unmaps, 0);
  EXPECT_EQ(device.opens, 2);
  EXPECT_EQ(device.closes, 2);
  EXPECT_FALSE(device.open_now());
}

}  // namespace
}  // namespace handeye
