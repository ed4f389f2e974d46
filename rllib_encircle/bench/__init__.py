"""Benchmarks behind ``encircle bench``: throughput of the simulator (:mod:`~.env`), of the model's PPO
minibatch (:mod:`~.model`), of whole PPO iterations (:mod:`~.train`, Ray) and of torch's thread waiting
(:mod:`~.waiting`). Each module imports torch and Ray only when it runs."""
