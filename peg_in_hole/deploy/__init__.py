"""The three layers as processes (paper §4.2): the decision process (policies on ONNX
Runtime) and the control process (force law, interpolation, safety, hand-off on the wall
clock) over TCP, with the arm behind the control process's backend."""
