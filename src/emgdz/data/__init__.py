"""Data model, the public dataset reader/writer, and splits."""

from emgdz.data.csvio import ReadLimits
from emgdz.data.errors import EMGFileError
from emgdz.data.quesada import load_quesada, write_quesada
from emgdz.data.schema import (
    DATASET_MUSCLES,
    PAPER_JOINTS,
    PAPER_MUSCLES,
    Dataset,
    MVCRecording,
    Subject,
    Trial,
)

__all__ = [
    "DATASET_MUSCLES", "PAPER_JOINTS", "PAPER_MUSCLES", "Dataset", "EMGFileError",
    "MVCRecording", "ReadLimits", "Subject", "Trial", "load_quesada", "write_quesada",
]
