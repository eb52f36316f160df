"""EMG processing: band-pass, rectification, envelope, MVC normalisation, resampling.

Offline zero-phase form (:func:`envelope` with ``causal=False``, the lab's ``filtfilt``
form) and causal streaming form (:class:`EnvelopeStream`, equal to
``envelope(..., causal=True)`` whatever the chunking) share one :class:`EnvelopeParams`.
"""

from emgdz.emg.envelope import EnvelopeParams, EnvelopeStream, envelope, mvc_from_recordings

__all__ = ["EnvelopeParams", "EnvelopeStream", "envelope", "mvc_from_recordings"]
