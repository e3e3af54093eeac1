"""Configuration of a run: :class:`~sim.config.scenario_config.ScenarioConfig` (nesting the
library's ControllerConfig and SequenceConfig), the one TOML loader, and the resolution of
defaults, run files, presets and explicit values into one validated configuration."""

__all__ = ["scenario_config", "loader", "run_config"]
