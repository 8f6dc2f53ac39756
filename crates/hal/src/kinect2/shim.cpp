// A small C ABI over libfreenect2 for activetouch-hal (feature `kinect2`): open a Kinect V2,
// stream IR + depth with the CPU pipeline, read the factory IR intrinsics, copy frames out.
#include <libfreenect2/libfreenect2.hpp>
#include <libfreenect2/frame_listener_impl.h>
#include <libfreenect2/packet_pipeline.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <new>
#include <string>

namespace {
void set_error(char *err, size_t len, const char *msg) {
  if (err == nullptr || len == 0) return;
  std::strncpy(err, msg, len - 1);
  err[len - 1] = '\0';
}
}  // namespace

struct at_fn2_device {
  libfreenect2::Freenect2 context;
  libfreenect2::Freenect2Device *device = nullptr;
  libfreenect2::SyncMultiFrameListener listener{libfreenect2::Frame::Ir | libfreenect2::Frame::Depth};
  bool streaming = false;
};

extern "C" {

// Opens the device with this serial number, or the first one when `serial` is null or empty.
at_fn2_device *at_fn2_open(const char *serial, char *err, size_t err_len) {
  at_fn2_device *d = new (std::nothrow) at_fn2_device();
  if (d == nullptr) {
    set_error(err, err_len, "out of memory");
    return nullptr;
  }
  if (d->context.enumerateDevices() == 0) {
    set_error(err, err_len, "no Kinect V2 found (check USB 3 connection and udev rules)");
    delete d;
    return nullptr;
  }
  std::string s = (serial != nullptr && serial[0] != '\0') ? std::string(serial)
                                                           : d->context.getDefaultDeviceSerialNumber();
  d->device = d->context.openDevice(s, new libfreenect2::CpuPacketPipeline());
  if (d->device == nullptr) {
    set_error(err, err_len, "libfreenect2 could not open the device");
    delete d;
    return nullptr;
  }
  d->device->setIrAndDepthFrameListener(&d->listener);
  if (!d->device->startStreams(false, true)) {
    set_error(err, err_len, "libfreenect2 could not start the depth stream");
    d->device->close();
    delete d->device;
    delete d;
    return nullptr;
  }
  d->streaming = true;
  return d;
}

void at_fn2_close(at_fn2_device *d) {
  if (d == nullptr) return;
  if (d->device != nullptr) {
    if (d->streaming) d->device->stop();
    d->device->close();
    delete d->device;
  }
  delete d;
}

// Factory intrinsics of the IR/depth camera (pixels). Returns 0 on success.
int at_fn2_intrinsics(at_fn2_device *d, double *fx, double *fy, double *cx, double *cy) {
  if (d == nullptr || d->device == nullptr) return -1;
  libfreenect2::Freenect2Device::IrCameraParams p = d->device->getIrCameraParams();
  *fx = p.fx;
  *fy = p.fy;
  *cx = p.cx;
  *cy = p.cy;
  return 0;
}

// Waits up to `timeout_ms` for the next frame pair and copies it into the caller's 512×424
// buffers: depth in whole millimetres (0 = invalid), IR clamped to 0..65535.
// Returns 0 on success, 1 on timeout, -1 on error.
int at_fn2_capture(at_fn2_device *d, int timeout_ms, uint16_t *depth_mm, uint16_t *ir,
                   size_t n_pixels, char *err, size_t err_len) {
  if (d == nullptr || d->device == nullptr) {
    set_error(err, err_len, "device is not open");
    return -1;
  }
  libfreenect2::FrameMap frames;
  if (!d->listener.waitForNewFrame(frames, timeout_ms)) return 1;
  libfreenect2::Frame *depth = frames[libfreenect2::Frame::Depth];
  libfreenect2::Frame *irf = frames[libfreenect2::Frame::Ir];
  int rc = 0;
  if (depth == nullptr || irf == nullptr || depth->width * depth->height != n_pixels ||
      irf->width * irf->height != n_pixels || depth->bytes_per_pixel != 4 || irf->bytes_per_pixel != 4) {
    set_error(err, err_len, "unexpected frame layout from libfreenect2 (expected 512x424 float)");
    rc = -1;
  } else {
    const float *dp = reinterpret_cast<const float *>(depth->data);
    const float *ip = reinterpret_cast<const float *>(irf->data);
    for (size_t i = 0; i < n_pixels; ++i) {
      float v = dp[i];
      depth_mm[i] = (std::isfinite(v) && v > 0.0f && v < 65535.0f) ? static_cast<uint16_t>(v + 0.5f) : 0;
      float g = ip[i];
      ir[i] = std::isfinite(g) ? static_cast<uint16_t>(g < 0.0f ? 0.0f : (g > 65535.0f ? 65535.0f : g)) : 0;
    }
  }
  d->listener.release(frames);
  return rc;
}

}  // extern "C"
