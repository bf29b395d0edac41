# dob_tools/bag/errors.py - the bag modules' error and size limits (ROS-free).
""":class:`BagError` and the size limits of a bag's files, shared by the reader and the scan."""

__all__ = ['BagError', 'MAX_MCAP_BYTES', 'MAX_METADATA_BYTES']

MAX_METADATA_BYTES = 4 * 1024 * 1024        # a bag's metadata.yaml
MAX_MCAP_BYTES = 64 * 1024 ** 3             # one storage file of a bag


class BagError(Exception):
    """A bag that cannot be read: one line naming the file and the reason."""
