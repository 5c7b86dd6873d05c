"""Refuse an oversize upload when it starts, not after the whole transfer.

viser's upload button sends a ``FileTransferStartUpload`` message with the file's size before
any of its parts, but has no size limit of its own and no public hook on that message: the
handle's ``on_upload`` fires only once every part has arrived (a 63 MB file took 94 s on a
loaded 2-core machine before it could be refused). This adapter adds a handler for the start
message. For an oversize file it drops viser's buffer for the transfer at once, so the parts
that follow are discarded as they arrive (nothing accumulates in memory, nothing is written),
acknowledges the whole size so the page's upload button is free again, and tells the studio,
which says so in the tab right away. The browser cannot be told to stop sending (viser's client
sends every part without waiting); the bytes still cross the socket and are thrown away.

It uses viser's private message plumbing (checked against viser 1.1.1; ``tests/
test_studio_server.py`` drives it with viser's own messages). If that plumbing is not there,
nothing is registered and the studio still refuses the file after the transfer.
"""

from __future__ import annotations

import logging

log = logging.getLogger("lndf.studio")


def refuse_oversize_uploads(server, upload_handle, limit_bytes: int, on_refused) -> bool:
    """Have ``server`` refuse uploads to ``upload_handle`` of more than ``limit_bytes`` when they
    start; ``on_refused(client, filename, size_bytes)`` is called (on viser's event loop: keep it
    short). Returns whether the hook could be installed."""
    try:
        # optional: viser's private upload messages; without them the size check runs after the upload
        from viser import _messages

        websock = server._websock_server
        states = server.gui._current_file_upload_states
        uuid = upload_handle._impl.uuid
        start_cls, ack_cls = _messages.FileTransferStartUpload, _messages.FileTransferPartAck
    except (AttributeError, ImportError):
        log.warning("this viser has no upload-start message the studio knows: oversize uploads are refused after "
                    "the transfer")
        return False

    def on_start(client_id, message) -> None:
        if message.source_component_uuid != uuid or message.size_bytes <= limit_bytes:
            return
        states.pop(message.transfer_uuid, None)  # later parts find no transfer and are dropped
        websock.queue_message(ack_cls(source_component_uuid=message.source_component_uuid,
                                      transfer_uuid=message.transfer_uuid,
                                      transferred_bytes=message.size_bytes, total_bytes=message.size_bytes))
        on_refused(server.get_clients().get(client_id), message.filename, int(message.size_bytes))

    websock.register_handler(start_cls, on_start)
    return True
