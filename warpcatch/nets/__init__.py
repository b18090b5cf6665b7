"""The frozen networks and their checkpoints, apart from the trainers.

What acting code (``policies``, ``quality``, ``system``, ``evaluation``, the tasks) needs to load
and run a trained module lives here, so it imports no training module (``warpcatch.learn``):

* :mod:`warpcatch.nets.checkpoint`: torch checkpoints with their JSON manifests, written and
  read atomically (the trainers write through it too);
* :mod:`warpcatch.nets.predictor`: the object state predictor's network (window and stream
  LSTM), its fused rollout and :class:`~warpcatch.nets.predictor.PredictorStream`.

The PPO policies' and the quality network's frozen forms are :mod:`warpcatch.policies` and
:mod:`warpcatch.quality`; both read their weights through :mod:`warpcatch.nets.checkpoint`.
"""
