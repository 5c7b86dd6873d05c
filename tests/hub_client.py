"""Run ``lndf dataset ...`` in a subprocess against the local Hub:
``python tests/hub_client.py push DIR --repo-id USER/NAME`` (the arguments after ``lndf dataset``).

huggingface_hub reads ``HF_ENDPOINT`` when first imported, so the Hub tests run the client in a
fresh process with the environment set. The one call the client sends to a hard-coded
huggingface.co address (dataset card validation) is routed to the local Hub as well.
"""

from __future__ import annotations

import os
import sys

import httpx
from huggingface_hub.utils import _http


class _ToLocalHub(httpx.HTTPTransport):
    def __init__(self, endpoint: str):
        super().__init__()
        self._local = httpx.URL(endpoint)

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        if request.url.host == "huggingface.co":
            request.url = request.url.copy_with(scheme=self._local.scheme, host=self._local.host,
                                                port=self._local.port)
            request.headers["Host"] = f"{self._local.host}:{self._local.port}"
        return super().handle_request(request)


def _client() -> httpx.Client:
    return httpx.Client(transport=_ToLocalHub(os.environ["HF_ENDPOINT"]),
                        event_hooks={"request": [_http.hf_request_event_hook]}, follow_redirects=True, timeout=30.0)


def main(argv: list[str]) -> int:
    """``lndf.cli.main`` for the dataset group only (the full CLI imports torch for other groups)."""
    import tyro

    from lndf.cli._dataset import DatasetCommand
    from lndf.errors import LndfError

    cmd = tyro.cli(DatasetCommand, args=argv, prog="lndf dataset", config=(tyro.conf.OmitSubcommandPrefixes,))
    try:
        return int(cmd.run() or 0)
    except LndfError as exc:
        print(f"lndf: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    _http.set_client_factory(_client)
    sys.exit(main(sys.argv[1:]))
