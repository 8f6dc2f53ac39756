// Stand-in declaration of libfreenect2's SyncMultiFrameListener (see ../../README.md).
#ifndef FAKE_LIBFREENECT2_FRAME_LISTENER_IMPL_H
#define FAKE_LIBFREENECT2_FRAME_LISTENER_IMPL_H

#include <libfreenect2/frame_listener.hpp>

#include <map>

namespace libfreenect2 {

typedef std::map<Frame::Type, Frame *> FrameMap;

class FakeStream;

class SyncMultiFrameListener : public FrameListener {
 public:
  explicit SyncMultiFrameListener(unsigned int frame_types);
  virtual ~SyncMultiFrameListener();

  bool hasNewFrame() const;
  bool waitForNewFrame(FrameMap &frame, int milliseconds);
  void waitForNewFrame(FrameMap &frame);
  void release(FrameMap &frame);
  virtual bool onNewFrame(Frame::Type type, Frame *frame);

 private:
  friend class FakeStream;
  unsigned int types_;
  FakeStream *stream_;
};

}  // namespace libfreenect2

#endif
