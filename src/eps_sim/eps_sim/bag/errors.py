"""Errors of the bag library (all derive from :class:`BagError`)."""
from __future__ import annotations


class BagError(Exception):
    """Any failure to write, read or recover a bag; the message names the path and the cause."""


class BagExistsError(BagError, FileExistsError):
    """The output path exists and ``overwrite`` was not given (or it is not a bag we may delete)."""


class BagWriteError(BagError, OSError):
    """Writing failed (unwritable directory, full disk, I/O error).

    What reached the disk before the failure stays readable: :meth:`BagWriter.close` finalizes
    it, or :func:`eps_sim.bag.recover_bag` rebuilds it if close could not.
    """


class BagNotFoundError(BagError, FileNotFoundError):
    """No bag directory (or no storage file) at the path."""


class BagTruncatedError(BagError):
    """The bag was not finalized (crashed recorder: no metadata.yaml or no MCAP footer)."""


class BagCorruptError(BagError):
    """The bag is damaged (a CRC or a record does not check out); ``eps-sim bag recover`` keeps what is intact."""


class BagEmptyError(BagError):
    """The bag holds no messages."""
