"""Experiment sweeps: presets (`preset`), the resumable parallel driver (`runner`), its SQLite store
(`db`), the worker side (`worker`), statistics (`stats`) and Table I / Fig. 1 (`report`)."""
