"""The on-disk cache of derived artefacts: its folders, entries and management
(:mod:`tsfault.cache.store`; ``tsfault cache info|clear``)."""
