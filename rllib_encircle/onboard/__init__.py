"""The policy as each robot runs it: its own sensing in, K rounds of messages with its neighbours, its action out.

The paper's policy is distributed (Sec. III-A): robot j encodes what it senses itself, broadcasts, and updates
its encoding from what its communication neighbours broadcast, K times, before its actor decides. The batched
``EncircleRLModule`` computes the same thing for a whole team at once from each robot's K-hop team view. Here
is the robot's side, torch only (no Ray, no team view):

- :mod:`~rllib_encircle.onboard.robot_policy`: ``RobotPolicy``, the module's weights cut into the three pieces a
  robot runs (encode, one communication round, decide), with their shapes;
- :mod:`~rllib_encircle.onboard.robot`: ``Robot``, the small stateful class one robot runs, and its ``Message``;
- :mod:`~rllib_encircle.onboard.team`: a team of ``Robot``s stepped message by message over a communication
  graph (the test bench that shows decentralised and batched actions equal);
- :mod:`~rllib_encircle.onboard.weights`: ``RobotPolicy`` to and from one safetensors file;
- :mod:`~rllib_encircle.onboard.onnx_export`: the pieces as ONNX graphs, and ``OnnxPieces``, which runs them in
  ONNX Runtime behind the same interface (needs the ``export`` extra).
"""
