#include "drivers/camera/aravis_camera.hpp"

#include <arv.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <asio/ip/address.hpp>
#include <cstring>
#include <optional>
#include <utility>

#include "drivers/camera/device_buffer.hpp"

namespace handeye {
namespace {

// What Aravis' error code says: no answer in time, no camera to talk to, or the camera's own refusal.
ErrorKind arv_error_kind(const GError* error) {
  if (!error || error->domain != ARV_DEVICE_ERROR) return ErrorKind::unavailable;
  switch (error->code) {
    case ARV_DEVICE_ERROR_TIMEOUT:
      return ErrorKind::timeout;
    case ARV_DEVICE_ERROR_NOT_CONNECTED:
    case ARV_DEVICE_ERROR_NOT_FOUND:
    case ARV_DEVICE_ERROR_TRANSFER_ERROR:
    case ARV_DEVICE_ERROR_NOT_CONTROLLER:  // another program holds the control channel
    case ARV_DEVICE_ERROR_PROTOCOL_ERROR_BUSY:
      return ErrorKind::unavailable;
    default:
      return ErrorKind::device;
  }
}

// Takes a GError out parameter's message and frees it.
std::unexpected<Error> arv_fail(std::string_view what, const std::string& id, GError* error) {
  const ErrorKind kind = arv_error_kind(error);
  std::string message = fmt::format("camera {}: {}: {}", id, what, error ? error->message : "failed");
  g_clear_error(&error);
  return fail(kind, std::move(message));
}

std::string text(const char* s) {
  return s ? s : "";
}

bool numeric_address(const std::string& id) {
  asio::error_code ec;
  asio::ip::make_address(id, ec);
  return !ec;
}

const char* status_text(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_SUCCESS:
      return "success but short payload";
    case ARV_BUFFER_STATUS_CLEARED:
      return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT:
      return "timeout: packets missing at the stream's frame retention";
    case ARV_BUFFER_STATUS_MISSING_PACKETS:
      return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID:
      return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH:
      return "size mismatch";
    case ARV_BUFFER_STATUS_FILLING:
      return "filling";
    case ARV_BUFFER_STATUS_ABORTED:
      return "aborted";
    default:
      return "unknown";
  }
}

constexpr guint32 kGvcpControlChannelPrivilege = 0x0a00;  // a GigE Vision bootstrap register
constexpr int kBuffers = 4;                               // stream buffers
constexpr std::string_view kConflict = "another application holds the camera's control (GigE Vision CCP)";

// The CCP register of the GigE Vision camera at `address`, read with one GVCP READREG of our own: Aravis
// would first try to take control, and wait out its GVCP timeout (2.5 s) when another application has
// it. Nothing when no answer comes within 2 x 100 ms (the caller's open reports that).
std::optional<guint32> read_privilege(const std::string& address) {
  sockaddr_in camera{};
  camera.sin_family = AF_INET;
  camera.sin_port = htons(3956);  // GVCP
  if (inet_pton(AF_INET, address.c_str(), &camera.sin_addr) != 1) return std::nullopt;
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return std::nullopt;
  std::optional<guint32> privilege;
  // Key 0x42, flag "acknowledge", READREG_CMD 0x0080, 4 bytes of payload, request id 1; the address.
  constexpr guint32 a = kGvcpControlChannelPrivilege;
  const std::array<unsigned char, 12> request{
      0x42, 0x01, 0x00, 0x80, 0x00, 0x04, 0x00, 0x01, a >> 24, (a >> 16) & 0xff, (a >> 8) & 0xff, a & 0xff};
  if (connect(fd, reinterpret_cast<const sockaddr*>(&camera), sizeof camera) == 0) {
    for (int attempt = 0; attempt < 2 && !privilege; ++attempt) {
      if (send(fd, request.data(), request.size(), 0) != static_cast<ssize_t>(request.size())) break;
      pollfd p{fd, POLLIN, 0};
      std::array<unsigned char, 64> ack{};
      // Status 0 (success), READREG_ACK 0x0081, request id 1, then the value (big-endian).
      if (poll(&p, 1, 100) == 1 && recv(fd, ack.data(), ack.size(), 0) >= 12 && ack[0] == 0 && ack[1] == 0 &&
          ack[2] == 0x00 && ack[3] == 0x81 && ack[7] == 0x01)
        privilege = guint32{ack[8]} << 24 | guint32{ack[9]} << 16 | guint32{ack[10]} << 8 | ack[11];
    }
  }
  ::close(fd);
  return privilege;
}

}  // namespace

// A float feature that the Aravis API finds under either of its names.
struct AravisFloatFeature {
  const char* what;  // the config key, in messages
  const char* names;
  const char* unit;
  gboolean (*available)(ArvCamera*, GError**);
  void (*bounds)(ArvCamera*, double*, double*, GError**);
  void (*set)(ArvCamera*, double, GError**);
};

namespace {

constexpr AravisFloatFeature kExposure{"exposure_us",
                                       "ExposureTime or ExposureTimeAbs",
                                       " us",
                                       arv_camera_is_exposure_time_available,
                                       arv_camera_get_exposure_time_bounds,
                                       arv_camera_set_exposure_time};
constexpr AravisFloatFeature kGain{"gain",
                                   "Gain or GainRaw",
                                   "",
                                   arv_camera_is_gain_available,
                                   arv_camera_get_gain_bounds,
                                   arv_camera_set_gain};

}  // namespace

AravisCamera::AravisCamera(AravisCameraConfig config) : config_(std::move(config)) {
  if (config_.release_when_idle.count() > 0)
    idle_ = std::jthread([this](std::stop_token stop) { release_when_idle(stop); });
}

AravisCamera::~AravisCamera() {
  idle_ = {};  // stopped and joined before the camera goes
  close();
  release_abandoned();  // waits out GVCP timeouts if the camera is still gone
}

CameraInfo AravisCamera::info() const {
  std::lock_guard lock(mutex_);
  return info_;
}

AravisCameraStats AravisCamera::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

void AravisCamera::release_when_idle(std::stop_token stop) {
  std::unique_lock lock(mutex_);
  while (!stop.stop_requested()) {
    if (!camera_) {
      used_.wait(lock, stop, [this] { return camera_ != nullptr; });
      continue;
    }
    const auto due = last_use_ + config_.release_when_idle;
    if (std::chrono::steady_clock::now() < due) {
      used_.wait_until(lock, stop, due, [] { return false; });
      continue;
    }
    close();  // Aravis leaves control as it lets go of the device
    ++stats_.releases;
  }
}

void AravisCamera::close() {
  if (camera_) arv_camera_stop_acquisition(camera_, nullptr);
  if (stream_) g_object_unref(stream_);
  if (camera_) g_object_unref(camera_);
  stream_ = nullptr;
  camera_ = nullptr;
}

void AravisCamera::abandon() {
  release_abandoned();
  abandoned_camera_ = std::exchange(camera_, nullptr);
  abandoned_stream_ = std::exchange(stream_, nullptr);
  ++stats_.lost;
}

void AravisCamera::release_abandoned() {
  if (abandoned_stream_) g_object_unref(abandoned_stream_);
  if (abandoned_camera_) g_object_unref(abandoned_camera_);
  abandoned_stream_ = nullptr;
  abandoned_camera_ = nullptr;
}

Result<void> AravisCamera::reopen() {
  using namespace std::chrono;
  const auto now = steady_clock::now();
  if (now < next_open_)
    return fail(ErrorKind::unavailable,
                fmt::format("camera {}: not connected; next reopen attempt in {} ms", config_.id,
                            duration_cast<milliseconds>(next_open_ - now).count() + 1));
  if (abandoned_camera_) {
    // Ask through the old connection first. A camera that is back answers at once, and the old
    // connection then lets go of it quickly, before the new one takes control (after that, each of its
    // farewell writes would be ignored and wait out the GVCP timeout).
    GError* error = nullptr;
    guint32 privilege = 0;
    arv_device_read_register(arv_camera_get_device(abandoned_camera_), kGvcpControlChannelPrivilege,
                             &privilege, &error);
    if (error) {
      back_off();
      return arv_fail("still not answering", config_.id, error);
    }
    release_abandoned();
  }
  return take();
}

Result<void> AravisCamera::open() {
  std::lock_guard lock(mutex_);
  return take();
}

Result<void> AravisCamera::take() {
  close();
  if (!numeric_address(config_.id) && !config_.allow_discovery)
    return fail(ErrorKind::invalid,
                fmt::format("camera '{}': not a numeric address, and discovery (which broadcasts on every "
                            "interface) is not allowed by the configuration",
                            config_.id));
  if (auto ok = check_control(); !ok) return ok;  // known at once: no back-off, the next grab asks again
  if (auto ok = open_device(); !ok) {
    close();
    back_off();
    return ok;
  }
  if (std::exchange(opened_, true)) ++stats_.reopens;
  backoff_ = {};
  next_open_ = {};
  last_use_ = std::chrono::steady_clock::now();
  used_.notify_all();
  return {};
}

void AravisCamera::back_off() {
  backoff_ = std::clamp(2 * backoff_, config_.reopen_backoff, 8 * config_.reopen_backoff);
  next_open_ = std::chrono::steady_clock::now() + backoff_;
}

// Before Aravis tries to take control: it would wait out a GVCP timeout on each command of the open.
Result<void> AravisCamera::check_control() const {
  constexpr guint32 kExclusive = 1, kControl = 2;  // the CCP's privilege bits
  const auto privilege = numeric_address(config_.id) ? read_privilege(config_.id) : std::nullopt;
  if (privilege && (*privilege & (kExclusive | kControl)))
    return fail(ErrorKind::unavailable, fmt::format("camera {}: {}", config_.id, kConflict));
  return {};
}

Result<void> AravisCamera::open_device() {
  GError* error = nullptr;
  camera_ = arv_camera_new(config_.id.c_str(), &error);
  if (!camera_) return arv_fail("cannot open", config_.id, error);
  // Taken in the moment between the check and Aravis' attempt (or a camera that hides its CCP).
  ArvDevice* device = arv_camera_get_device(camera_);
  if (ARV_IS_GV_DEVICE(device) && !arv_gv_device_is_controller(ARV_GV_DEVICE(device)))
    return fail(ErrorKind::unavailable, fmt::format("camera {}: {}", config_.id, kConflict));
  if (auto ok = configure(); !ok) return ok;

  gint x, y, w, h;
  arv_camera_get_region(camera_, &x, &y, &w, &h, nullptr);
  info_ = {text(arv_camera_get_vendor_name(camera_, nullptr)),
           text(arv_camera_get_model_name(camera_, nullptr)),
           text(arv_camera_get_device_serial_number(camera_, nullptr)), w, h};
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
  if (!stream_) return arv_fail("cannot create the stream", config_.id, error);
  const guint payload = arv_camera_get_payload(camera_, nullptr);
  for (int i = 0; i < kBuffers; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
  arv_camera_start_acquisition(camera_, &error);
  if (error) return arv_fail("cannot start acquisition", config_.id, error);
  return {};
}

// Everything, every time the camera is taken: another application may have changed it meanwhile.
Result<void> AravisCamera::configure() {
  GError* error = nullptr;
  const ArvPixelFormat format =
      config_.settings.format == PixelFormat::mono8 ? ARV_PIXEL_FORMAT_MONO_8 : ARV_PIXEL_FORMAT_MONO_16;
  arv_camera_set_pixel_format(camera_, format, &error);
  if (!error) arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  if (error) return arv_fail("cannot configure", config_.id, error);
  if (auto ok = set_region(); !ok) return ok;
  if (auto ok = set_trigger(); !ok) return ok;
  if (auto ok = apply(kExposure, config_.settings.exposure_us); !ok) return std::unexpected(ok.error());
  if (config_.gain_configured)
    if (auto ok = apply(kGain, config_.settings.gain); !ok) return std::unexpected(ok.error());
  return {};
}

// Binning, then the size (the sensor's bounds are the binned sensor's), then the offset within it.
Result<void> AravisCamera::set_region() {
  GError* error = nullptr;
  const bool binning = arv_camera_is_binning_available(camera_, nullptr);
  const bool offset = arv_camera_is_region_offset_available(camera_, nullptr);
  if (!binning && config_.binning != 1)
    return fail(ErrorKind::invalid, fmt::format("camera {}: binning = {} configured, but the camera has no "
                                                "BinningHorizontal/BinningVertical",
                                                config_.id, config_.binning));
  if (!offset && (config_.offset_x || config_.offset_y))
    return fail(ErrorKind::invalid,
                fmt::format("camera {}: offset_x/offset_y configured, but the camera has no OffsetX/OffsetY",
                            config_.id));
  if (binning) arv_camera_set_binning(camera_, config_.binning, config_.binning, &error);
  gint min_w = 0, max_w = 0, min_h = 0, max_h = 0;
  if (!error) arv_camera_get_width_bounds(camera_, &min_w, &max_w, &error);
  if (!error) arv_camera_get_height_bounds(camera_, &min_h, &max_h, &error);
  if (error) return arv_fail("cannot configure binning", config_.id, error);
  const int w = config_.settings.width ? config_.settings.width : max_w;
  const int h = config_.settings.height ? config_.settings.height : max_h;
  // Aravis writes what it is given; the camera may take a size past its sensor without a word.
  if (config_.offset_x + w > max_w || config_.offset_y + h > max_h)
    return fail(
        ErrorKind::invalid,
        fmt::format("camera {}: sensor.yaml's {}x{} image at offset ({}, {}) does not fit the camera's "
                    "{}x{} sensor at binning {}",
                    config_.id, w, h, config_.offset_x, config_.offset_y, max_w, max_h, config_.binning));
  arv_camera_set_region(camera_, config_.offset_x, config_.offset_y, w, h, &error);
  if (error) return arv_fail("cannot set the region", config_.id, error);
  return check_region();
}

// The image must be the size sensor.yaml was calibrated at: what the camera reads back is what it sends.
Result<void> AravisCamera::check_region() const {
  GError* error = nullptr;
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera_, &x, &y, &w, &h, &error);
  if (error) return arv_fail("cannot read the region", config_.id, error);
  const auto& s = config_.settings;
  if ((s.width && w != s.width) || (s.height && h != s.height) || x != config_.offset_x ||
      y != config_.offset_y)
    return fail(
        ErrorKind::invalid,
        fmt::format("camera {}: delivers {}x{} at offset ({}, {}), not sensor.yaml's {}x{} at ({}, {})",
                    config_.id, w, h, x, y, s.width, s.height, config_.offset_x, config_.offset_y));
  return {};
}

// The trigger source the configuration names, as the camera calls it, if the camera offers it.
Result<std::string> AravisCamera::trigger_source() const {
  const std::string source = config_.trigger == "software" ? "Software" : config_.trigger;
  GError* error = nullptr;
  guint n = 0;
  const char** sources =
      arv_camera_dup_available_enumerations_as_strings(camera_, "TriggerSource", &n, &error);
  if (error) return arv_fail("cannot read the trigger sources", config_.id, error);
  const bool offered = std::ranges::find(sources, sources + n, source) != sources + n;
  const std::string all = n ? fmt::format("{}", fmt::join(sources, sources + n, ", ")) : "none";
  g_free(sources);
  if (!offered)
    return fail(ErrorKind::invalid,
                fmt::format("camera {}: trigger = \"{}\", but the camera's trigger sources are {} (or use "
                            "\"free-run\")",
                            config_.id, config_.trigger, all));
  return source;
}

Result<void> AravisCamera::set_trigger() {
  GError* error = nullptr;
  frame_period_ = {};
  if (config_.trigger == "free-run") {
    arv_camera_clear_triggers(camera_, &error);
  } else {
    auto source = trigger_source();
    if (!source) return std::unexpected(source.error());
    arv_camera_set_trigger(camera_, source->c_str(), &error);
  }
  if (error) return arv_fail("cannot set the trigger", config_.id, error);
  if (config_.trigger == "software") return {};
  const double rate = arv_camera_get_frame_rate(camera_, &error);
  g_clear_error(&error);
  if (!(rate > 0))
    return fail(
        ErrorKind::invalid,
        fmt::format("camera {}: trigger = \"{}\" needs the camera's frame rate (AcquisitionFrameRate) "
                    "to tell the frames exposed after a grab began",
                    config_.id, config_.trigger));
  frame_period_ = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / rate));
  return {};
}

// Out of the camera's range is an error naming it: cameras clamp such a value, or take it, silently.
Result<AravisCamera::Applied> AravisCamera::apply(const AravisFloatFeature& feature, double value) {
  GError* error = nullptr;
  const bool present = feature.available(camera_, &error);
  if (error) return arv_fail(fmt::format("cannot read {}", feature.names), config_.id, error);
  if (!present) return Applied::absent;
  double min = 0, max = 0;
  feature.bounds(camera_, &min, &max, &error);
  if (error) return arv_fail(fmt::format("cannot read the bounds of {}", feature.names), config_.id, error);
  if (value < min || value > max)
    return fail(ErrorKind::invalid,
                fmt::format("camera {}: {} = {}{} is outside the camera's range {}..{}{}", config_.id,
                            feature.what, value, feature.unit, min, max, feature.unit));
  feature.set(camera_, value, &error);
  if (error) return arv_fail(fmt::format("cannot set {}", feature.what), config_.id, error);
  return Applied::set;
}

Result<void> AravisCamera::set_exposure_us(double exposure_us) {
  std::lock_guard lock(mutex_);
  config_.settings.exposure_us = exposure_us;
  if (!camera_) return {};
  auto applied = apply(kExposure, exposure_us);
  if (!applied) return std::unexpected(applied.error());
  if (*applied == Applied::absent)
    return fail(ErrorKind::device,
                fmt::format("camera {}: has no exposure control ({}): exposure_us not applied", config_.id,
                            kExposure.names));
  return {};
}

Result<void> AravisCamera::set_gain(double gain) {
  std::lock_guard lock(mutex_);
  config_.settings.gain = gain;
  if (!camera_ || !config_.gain_configured) return {};
  auto applied = apply(kGain, gain);
  if (!applied) return std::unexpected(applied.error());
  if (*applied == Applied::absent)
    return fail(ErrorKind::device,
                fmt::format("camera {}: has no gain ({}): gain not applied", config_.id, kGain.names));
  return {};
}

// Frames that came before the grab were exposed before it.
void AravisCamera::drain() {
  for (int i = 0; i < kBuffers; ++i) {
    ArvBuffer* buffer = arv_stream_try_pop_buffer(stream_);
    if (!buffer) return;
    arv_stream_push_buffer(stream_, buffer);
  }
}

// The next frame exposed after `begun`, or none by the deadline. Without a trigger command the frame in
// flight when the grab began was exposed before it: a frame counts only from an exposure and a frame
// period (its readout's longest) after `begun` on (Aravis stamps a buffer when its first packet comes).
ArvBuffer* AravisCamera::next_frame(std::chrono::steady_clock::time_point deadline,
                                    std::chrono::system_clock::time_point begun) {
  using namespace std::chrono;
  const auto exposure =
      duration_cast<nanoseconds>(duration<double, std::micro>(config_.settings.exposure_us));
  const auto first = duration_cast<nanoseconds>(begun.time_since_epoch()) + exposure + frame_period_;
  for (;;) {
    const auto left = std::max(duration_cast<microseconds>(deadline - steady_clock::now()), microseconds{0});
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(left.count()));
    if (!buffer || frame_period_ == nanoseconds{0} ||
        nanoseconds(arv_buffer_get_system_timestamp(buffer)) >= first)
      return buffer;
    ++stats_.stale;
    arv_stream_push_buffer(stream_, buffer);
  }
}

Result<Frame> AravisCamera::grab(std::chrono::milliseconds timeout) {
  using namespace std::chrono;
  std::lock_guard lock(mutex_);
  if (!camera_) {  // gone earlier (cable pulled, camera restarted), released when idle, or given up on
    if (auto ok = reopen(); !ok) return std::unexpected(ok.error());
  }
  last_use_ = steady_clock::now();
  const auto deadline = last_use_ + timeout;
  const auto begun = system_clock::now();
  drain();
  int incomplete = 0;
  ArvBufferStatus status = ARV_BUFFER_STATUS_UNKNOWN;
  for (int attempt = 0; attempt <= config_.retries; ++attempt) {
    GError* error = nullptr;
    if (config_.trigger == "software") arv_camera_software_trigger(camera_, &error);
    if (error) {  // the camera does not acknowledge commands any more: gone
      abandon();
      return arv_fail("lost, reopening on the next grab (software trigger)", config_.id, error);
    }
    ArvBuffer* buffer = next_frame(deadline, begun);
    if (!buffer) {
      ++stats_.timeouts;
      close();  // the frame may still come: a new stream will not take it for the next grab's
      return fail(ErrorKind::timeout,
                  fmt::format("camera {}: frame lost: none within {} ms ({} incomplete before)", config_.id,
                              timeout.count(), incomplete));
    }
    status = arv_buffer_get_status(buffer);
    std::optional<Frame> frame;
    if (status == ARV_BUFFER_STATUS_SUCCESS) {
      size_t size = 0;
      const void* data = arv_buffer_get_data(buffer, &size);
      const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
      const bool mono8 = arv_buffer_get_image_pixel_format(buffer) == ARV_PIXEL_FORMAT_MONO_8;
      if (auto view = image_in_buffer(data, size, w, h, mono8 ? CV_8UC1 : CV_16UC1))
        frame = received_frame(view->clone(), arv_buffer_get_frame_id(buffer));
    }
    arv_stream_push_buffer(stream_, buffer);
    if (frame) {
      last_use_ = steady_clock::now();
      return std::move(*frame);
    }
    ++stats_.incomplete;
    ++incomplete;
    if (steady_clock::now() >= deadline) break;
  }
  close();  // the next grab reopens the device
  return fail(
      ErrorKind::device,  // it answered, with broken frames only
      fmt::format("camera {}: {} incomplete frames (packets lost; last buffer status: {}), none complete "
                  "within {} ms",
                  config_.id, incomplete, status_text(status), timeout.count()));
}

}  // namespace handeye
