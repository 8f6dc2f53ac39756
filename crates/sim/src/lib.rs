//! Simulated tactile sensors and worlds: TacTip, iCub fingertip, rolling cylinder, Kinect V2, replay.
