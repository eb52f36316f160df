"""One function per figure: ``(results, ax=None) -> Figure``."""
