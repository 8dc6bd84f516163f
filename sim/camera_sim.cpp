#include "sim/camera_sim.hpp"

#include <arv.h>
#include <fmt/format.h>

#include <atomic>
#include <cstring>
#include <mutex>

#include "sim/sim_ports.hpp"

namespace handeye {

struct CameraSim::Impl {
  ArvGvFakeCamera* fake = nullptr;
  std::mutex mutex;
  cv::Mat laser_on, laser_off;
  std::function<bool()> laser_is_on;
  std::atomic<int> frames_to_fail{0};
  guint32 packet_size_register = 0;  // the client's setting, while frames fail (fill thread only)
  bool failing = false;

  ~Impl() {
    if (fake) g_object_unref(fake);
  }

  static void fill(ArvBuffer* buffer, void* self, guint32, guint32, ArvPixelFormat) {
    auto* impl = static_cast<Impl*>(self);
    size_t ignored = 0;
    auto* data = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, &ignored)));
    const size_t payload = arv_fake_camera_get_payload(arv_gv_fake_camera_get_fake_camera(impl->fake));
    impl->inject_faults();
    std::lock_guard lock(impl->mutex);
    const cv::Mat& frame = !impl->laser_is_on || impl->laser_is_on() ? impl->laser_on : impl->laser_off;
    if (frame.empty() || frame.total() != payload) {
      std::memset(data, 0, payload);  // nothing to show yet, or a region the frame does not fit
      return;
    }
    std::memcpy(data, frame.data, payload);
  }

  // The fake camera reads the stream's packet size after this callback, for the frame being filled. Size 0
  // sends the whole payload as one data packet, which UDP refuses (EMSGSIZE).
  void inject_faults() {
    constexpr guint32 kPacketSize = 0x0d04;  // GevSCPSPacketSize, stream channel 0
    ArvFakeCamera* camera = arv_gv_fake_camera_get_fake_camera(fake);
    int n = frames_to_fail.load();
    while (n > 0 && !frames_to_fail.compare_exchange_weak(n, n - 1)) {
    }
    guint32 now = 0;
    arv_fake_camera_read_register(camera, kPacketSize, &now);
    if (n > 0 && !failing) {
      packet_size_register = now;
      arv_fake_camera_write_register(camera, kPacketSize, now & 0xffff0000u);
      failing = true;
    } else if (n <= 0 && failing) {
      // Unless a client has set its own packet size since (a reopen negotiates one).
      if ((now & 0xffffu) == 0) arv_fake_camera_write_register(camera, kPacketSize, packet_size_register);
      failing = false;
    }
  }
};

CameraSim::CameraSim(std::unique_ptr<Impl> impl, std::string address)
    : impl_(std::move(impl)), address_(std::move(address)) {}

CameraSim::~CameraSim() = default;

Result<std::unique_ptr<CameraSim>> CameraSim::start(const std::string& address, const std::string& serial,
                                                    const std::string& genicam) {
  if (auto free = udp_port_free(address, kGvcpPort); !free)
    return fail(free.error(), "simulated camera (GigE Vision GVCP): ");
  auto impl = std::make_unique<Impl>();
  impl->fake = arv_gv_fake_camera_new_full(address.c_str(), serial.c_str(),
                                           genicam.empty() ? nullptr : genicam.c_str());
  if (!impl->fake || !arv_gv_fake_camera_is_running(impl->fake))
    return fail(ErrorKind::unavailable,
                fmt::format("simulated camera: cannot serve GigE Vision on {} (UDP 3956 in use?)", address));
  arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(impl->fake), &Impl::fill, impl.get());
  return std::unique_ptr<CameraSim>(new CameraSim(std::move(impl), address));
}

void CameraSim::set_frame(const cv::Mat& mono8) {
  set_frames(mono8, mono8);
}

void CameraSim::set_frames(const cv::Mat& laser_on, const cv::Mat& laser_off) {
  cv::Mat on = laser_on.clone(), off = laser_off.clone();  // continuous, as the fill callback copies whole
  std::lock_guard lock(impl_->mutex);
  impl_->laser_on = std::move(on);
  impl_->laser_off = std::move(off);
}

void CameraSim::set_laser(std::function<bool()> laser_is_on) {
  std::lock_guard lock(impl_->mutex);
  impl_->laser_is_on = std::move(laser_is_on);
}

void CameraSim::pulse_line() {
  constexpr guint32 kTriggerCommand = 0x30c;  // what TriggerSoftware writes in Aravis' own GenICam XML
  arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(impl_->fake), kTriggerCommand, 1);
}

void CameraSim::fail_next_frames(int n) {
  impl_->frames_to_fail = n;
}

}  // namespace handeye
