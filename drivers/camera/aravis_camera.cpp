#include "drivers/camera/aravis_camera.hpp"

#include <arv.h>
#include <fmt/format.h>

#include <asio/ip/address.hpp>
#include <cstring>

#include "drivers/camera/device_buffer.hpp"

namespace handeye {
namespace {

// Takes a GError out parameter's message and frees it.
std::unexpected<Error> arv_fail(std::string_view what, const std::string& id, GError* error) {
  std::string message = fmt::format("camera {}: {}: {}", id, what, error ? error->message : "failed");
  g_clear_error(&error);
  return std::unexpected(Error{std::move(message)});
}

std::string text(const char* s) {
  return s ? s : "";
}

bool numeric_address(const std::string& id) {
  asio::error_code ec;
  asio::ip::make_address(id, ec);
  return !ec;
}

}  // namespace

AravisCamera::AravisCamera(AravisCameraConfig config) : config_(std::move(config)) {}

AravisCamera::~AravisCamera() {
  close();
}

void AravisCamera::close() {
  if (camera_) arv_camera_stop_acquisition(camera_, nullptr);
  if (stream_) g_object_unref(stream_);
  if (camera_) g_object_unref(camera_);
  stream_ = nullptr;
  camera_ = nullptr;
}

Result<void> AravisCamera::open() {
  close();
  if (!numeric_address(config_.id) && !config_.allow_discovery)
    return fail(
        fmt::format("camera '{}': not a numeric address, and discovery (which broadcasts on every "
                    "interface) is not allowed by the configuration",
                    config_.id));
  GError* error = nullptr;
  camera_ = arv_camera_new(config_.id.c_str(), &error);
  if (!camera_) return arv_fail("cannot open", config_.id, error);
  const ArvPixelFormat format =
      config_.format == PixelFormat::mono8 ? ARV_PIXEL_FORMAT_MONO_8 : ARV_PIXEL_FORMAT_MONO_16;
  gint min_w = 0, max_w = 0, min_h = 0, max_h = 0;
  arv_camera_get_width_bounds(camera_, &min_w, &max_w, &error);
  if (!error) arv_camera_get_height_bounds(camera_, &min_h, &max_h, &error);
  if (!error)
    arv_camera_set_region(camera_, 0, 0, config_.width ? config_.width : max_w,
                          config_.height ? config_.height : max_h, &error);
  if (!error) arv_camera_set_pixel_format(camera_, format, &error);
  if (!error) arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  // Software trigger: one frame for each grab, taken when asked for (after the laser has settled).
  if (!error) arv_camera_set_trigger(camera_, "Software", &error);
  if (error) return arv_fail("cannot configure", config_.id, error);
  if (auto ok = set_exposure_us(config_.exposure_us); !ok) return ok;
  if (auto ok = set_gain(config_.gain); !ok) return ok;

  gint x, y, w, h;
  arv_camera_get_region(camera_, &x, &y, &w, &h, nullptr);
  info_ = {text(arv_camera_get_vendor_name(camera_, nullptr)),
           text(arv_camera_get_model_name(camera_, nullptr)),
           text(arv_camera_get_device_serial_number(camera_, nullptr)), w, h};
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
  if (!stream_) return arv_fail("cannot create the stream", config_.id, error);
  const guint payload = arv_camera_get_payload(camera_, nullptr);
  for (int i = 0; i < 4; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
  arv_camera_start_acquisition(camera_, &error);
  if (error) return arv_fail("cannot start acquisition", config_.id, error);
  return {};
}

Result<void> AravisCamera::set_exposure_us(double exposure_us) {
  if (!camera_) return fail(fmt::format("camera {}: not open", config_.id));
  GError* error = nullptr;
  // arv_camera_set_exposure_time finds ExposureTime or ExposureTimeAbs, whichever the device has.
  arv_camera_set_exposure_time(camera_, exposure_us, &error);
  if (error) return arv_fail("cannot set exposure", config_.id, error);
  return {};
}

Result<void> AravisCamera::set_gain(double gain) {
  if (!camera_) return fail(fmt::format("camera {}: not open", config_.id));
  GError* error = nullptr;
  arv_camera_set_gain(camera_, gain, &error);
  if (error) return arv_fail("cannot set gain", config_.id, error);
  return {};
}

Result<Frame> AravisCamera::grab_once(std::chrono::milliseconds timeout) {
  GError* error = nullptr;
  arv_camera_software_trigger(camera_, &error);
  if (error) return arv_fail("software trigger", config_.id, error);
  ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(timeout.count()) * 1000);
  if (!buffer) return fail(fmt::format("camera {}: no frame within {} ms", config_.id, timeout.count()));
  const ArvBufferStatus status = arv_buffer_get_status(buffer);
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
  if (!frame) {
    ++incomplete_;
    return fail(
        fmt::format("camera {}: incomplete frame (buffer status {})", config_.id, static_cast<int>(status)));
  }
  return std::move(*frame);
}

Result<Frame> AravisCamera::grab(std::chrono::milliseconds timeout) {
  if (!camera_) {  // gone earlier (cable pulled, camera restarted): reopen
    if (auto ok = open(); !ok) return std::unexpected(ok.error());
  }
  Result<Frame> frame = fail("not tried");
  for (int attempt = 0; attempt <= config_.retries; ++attempt) {
    frame = grab_once(timeout);
    if (frame) return frame;
  }
  close();  // the next grab reopens the device
  return frame;
}

}  // namespace handeye
