"""One simulated pick: the scenario loop on top of the library's pick sequence
(:class:`sdh_control.sequencer.PickSequence`), the grasp monitor and the time-series recorder."""

__all__ = ["scenario", "monitor", "recorder"]
