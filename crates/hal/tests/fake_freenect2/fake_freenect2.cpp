// A fake Kinect V2 behind stand-in libfreenect2 declarations, for CI (see README.md).
#include <libfreenect2/frame_listener_impl.h>
#include <libfreenect2/libfreenect2.hpp>
#include <libfreenect2/packet_pipeline.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

namespace libfreenect2 {

namespace {
const size_t kWidth = 512;
const size_t kHeight = 424;

bool env_is(const char *name, const char *value) {
  const char *v = std::getenv(name);
  return v != 0 && std::strcmp(v, value) == 0;
}
}  // namespace

class FakeStream {
 public:
  size_t sequence = 0;
  static void attach(SyncMultiFrameListener *listener, FakeStream *stream) {
    listener->stream_ = stream;
  }
  static FakeStream *of(const SyncMultiFrameListener *listener) { return listener->stream_; }
};

Frame::Frame(size_t w, size_t h, size_t bpp, unsigned char *data_)
    : timestamp(0), sequence(0), width(w), height(h), bytes_per_pixel(bpp), data(data_),
      exposure(0), gain(0), gamma(0), status(0), format(Float), owned_(0) {
  if (data == 0) {
    owned_ = new unsigned char[w * h * bpp];
    data = owned_;
  }
}

Frame::~Frame() { delete[] owned_; }

FrameListener::~FrameListener() {}

SyncMultiFrameListener::SyncMultiFrameListener(unsigned int frame_types)
    : types_(frame_types), stream_(0) {}

SyncMultiFrameListener::~SyncMultiFrameListener() {}

bool SyncMultiFrameListener::hasNewFrame() const { return stream_ != 0; }

bool SyncMultiFrameListener::onNewFrame(Frame::Type, Frame *) { return false; }

bool SyncMultiFrameListener::waitForNewFrame(FrameMap &frames, int) {
  FakeStream *stream = FakeStream::of(this);
  if (stream == 0 || env_is("FAKE_FREENECT2_TIMEOUT", "1")) return false;
  const size_t seq = stream->sequence++;
  if (types_ & Frame::Depth) {
    Frame *depth = new Frame(kWidth, kHeight, 4);
    depth->sequence = seq;
    float *d = reinterpret_cast<float *>(depth->data);
    for (size_t v = 0; v < kHeight; ++v) {
      for (size_t u = 0; u < kWidth; ++u) {
        const bool square = u >= kWidth / 2 - 50 && u < kWidth / 2 + 50 && v >= kHeight / 2 - 50 &&
                            v < kHeight / 2 + 50;
        d[v * kWidth + u] = square ? 900.0f : 1000.0f;
      }
    }
    d[0] = std::numeric_limits<float>::quiet_NaN();
    d[1] = -5.0f;
    d[2] = 70000.0f;
    d[3] = static_cast<float>(seq + 1);
    frames[Frame::Depth] = depth;
  }
  if (types_ & Frame::Ir) {
    Frame *ir = new Frame(kWidth, kHeight, 4);
    ir->sequence = seq;
    float *p = reinterpret_cast<float *>(ir->data);
    for (size_t i = 0; i < kWidth * kHeight; ++i) p[i] = 1000.0f + static_cast<float>(i % kWidth);
    frames[Frame::Ir] = ir;
  }
  return true;
}

void SyncMultiFrameListener::waitForNewFrame(FrameMap &frames) { waitForNewFrame(frames, -1); }

void SyncMultiFrameListener::release(FrameMap &frames) {
  for (FrameMap::iterator it = frames.begin(); it != frames.end(); ++it) delete it->second;
  frames.clear();
}

PacketPipeline::~PacketPipeline() {}
CpuPacketPipeline::CpuPacketPipeline() {}
CpuPacketPipeline::~CpuPacketPipeline() {}

Freenect2Device::~Freenect2Device() {}

namespace {
class FakeDevice : public Freenect2Device {
 public:
  FakeDevice(const std::string &serial, const PacketPipeline *pipeline)
      : serial_(serial), pipeline_(pipeline), listener_(0) {}
  ~FakeDevice() { delete pipeline_; }

  std::string getSerialNumber() { return serial_; }
  IrCameraParams getIrCameraParams() {
    IrCameraParams p;
    p.fx = 366.25f;
    p.fy = 366.25f;
    p.cx = 256.5f;
    p.cy = 207.0f;
    p.k1 = p.k2 = p.k3 = p.p1 = p.p2 = 0.0f;
    return p;
  }
  void setIrAndDepthFrameListener(FrameListener *listener) {
    listener_ = dynamic_cast<SyncMultiFrameListener *>(listener);
  }
  bool start() { return startStreams(true, true); }
  bool startStreams(bool, bool depth) {
    if (depth && listener_ != 0) FakeStream::attach(listener_, &stream_);
    return true;
  }
  bool stop() {
    if (listener_ != 0) FakeStream::attach(listener_, 0);
    return true;
  }
  bool close() { return stop(); }

 private:
  std::string serial_;
  const PacketPipeline *pipeline_;
  SyncMultiFrameListener *listener_;
  FakeStream stream_;
};
}  // namespace

Freenect2::Freenect2(void *) {}
Freenect2::~Freenect2() {}

int Freenect2::enumerateDevices() { return env_is("FAKE_FREENECT2_DEVICES", "0") ? 0 : 1; }

std::string Freenect2::getDeviceSerialNumber(int) { return "FAKE0001"; }

std::string Freenect2::getDefaultDeviceSerialNumber() { return getDeviceSerialNumber(0); }

Freenect2Device *Freenect2::openDevice(const std::string &serial, const PacketPipeline *factory) {
  if (serial != getDefaultDeviceSerialNumber()) {
    delete factory;
    return 0;
  }
  return new FakeDevice(serial, factory);
}

Freenect2Device *Freenect2::openDefaultDevice(const PacketPipeline *factory) {
  return openDevice(getDefaultDeviceSerialNumber(), factory);
}

}  // namespace libfreenect2
