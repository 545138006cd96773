"""ALFA real flights: reader, identification, intended commands, diagnosis.

The modules: ``reader`` (sequences and their topics, validated before anything is allocated), ``signals``
(resampling, air velocity from the wind estimate), ``identify`` (the T-28's response and its autopilot from
fault-free flights), ``command`` (the intended commands), ``model`` (the model file), ``evaluate`` (detection,
the thrust-loss channel, hypothesis isolation, leave one flight out), ``observer_check`` and ``figures``.
"""

__all__ = []
