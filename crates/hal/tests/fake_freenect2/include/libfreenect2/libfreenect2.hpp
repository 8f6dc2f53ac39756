// Stand-in declarations of libfreenect2's Freenect2 and Freenect2Device (see ../../README.md).
#ifndef FAKE_LIBFREENECT2_HPP
#define FAKE_LIBFREENECT2_HPP

#include <libfreenect2/frame_listener.hpp>
#include <libfreenect2/packet_pipeline.h>

#include <string>

namespace libfreenect2 {

class Freenect2Device {
 public:
  struct IrCameraParams {
    float fx, fy, cx, cy;
    float k1, k2, k3, p1, p2;
  };

  virtual ~Freenect2Device();
  virtual std::string getSerialNumber() = 0;
  virtual IrCameraParams getIrCameraParams() = 0;
  virtual void setIrAndDepthFrameListener(FrameListener *listener) = 0;
  virtual bool start() = 0;
  virtual bool startStreams(bool rgb, bool depth) = 0;
  virtual bool stop() = 0;
  virtual bool close() = 0;
};

class Freenect2 {
 public:
  explicit Freenect2(void *usb_context = 0);
  virtual ~Freenect2();

  int enumerateDevices();
  std::string getDeviceSerialNumber(int idx);
  std::string getDefaultDeviceSerialNumber();
  Freenect2Device *openDevice(const std::string &serial, const PacketPipeline *factory);
  Freenect2Device *openDefaultDevice(const PacketPipeline *factory);
};

}  // namespace libfreenect2

#endif
