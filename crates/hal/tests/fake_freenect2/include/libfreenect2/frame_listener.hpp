// Stand-in declarations of libfreenect2's Frame and FrameListener (see ../../README.md).
#ifndef FAKE_LIBFREENECT2_FRAME_LISTENER_HPP
#define FAKE_LIBFREENECT2_FRAME_LISTENER_HPP

#include <cstddef>
#include <cstdint>

namespace libfreenect2 {

class Frame {
 public:
  enum Type { Color = 1, Ir = 2, Depth = 4 };
  enum Format { Invalid = 0, Raw = 1, Float = 2, BGRX = 4, RGBX = 5, Gray = 6 };

  size_t timestamp;
  size_t sequence;
  size_t width;
  size_t height;
  size_t bytes_per_pixel;
  unsigned char *data;
  float exposure;
  float gain;
  float gamma;
  uint32_t status;
  Format format;

  Frame(size_t width, size_t height, size_t bytes_per_pixel, unsigned char *data_ = 0);
  virtual ~Frame();

 private:
  unsigned char *owned_;
};

class FrameListener {
 public:
  virtual ~FrameListener();
  virtual bool onNewFrame(Frame::Type type, Frame *frame) = 0;
};

}  // namespace libfreenect2

#endif
