//! Hardware drivers: TacTip camera and pin tracking, iCub fingertip over CAN, Kinect V2, and the ABB drivers.
