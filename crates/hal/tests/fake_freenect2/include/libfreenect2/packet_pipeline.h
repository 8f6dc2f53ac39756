// Stand-in declarations of libfreenect2's packet pipelines (see ../../README.md).
#ifndef FAKE_LIBFREENECT2_PACKET_PIPELINE_H
#define FAKE_LIBFREENECT2_PACKET_PIPELINE_H

namespace libfreenect2 {

class PacketPipeline {
 public:
  virtual ~PacketPipeline();
};

class CpuPacketPipeline : public PacketPipeline {
 public:
  CpuPacketPipeline();
  virtual ~CpuPacketPipeline();
};

}  // namespace libfreenect2

#endif
