"""A minimal rosbridge-protocol endpoint on 127.0.0.1 for the publisher tests.

It records every JSON op it receives as (connection number, op); `stop()` closes it and its
connections, `start(port)` opens it again (the same port: a bridge restarted). With `reading`
cleared a connection stops reading (websockets then stops taking data off the socket), as a
bridge on a slow link does.
"""
from __future__ import annotations

import asyncio
import itertools
import json
import threading

from websockets.asyncio.server import serve


class RosbridgeStub:
    def __init__(self):
        self.ops: list[tuple[int, dict]] = []
        self.port: int | None = None
        self.reading = threading.Event()
        self.reading.set()
        self._conn_ids = itertools.count(1)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server = None

    async def _handler(self, ws) -> None:
        n = next(self._conn_ids)
        while True:
            while not self.reading.is_set():
                await asyncio.sleep(0.02)
            try:
                text = await ws.recv()
            except Exception:  # the client went away or the server is stopping
                return
            self.ops.append((n, json.loads(text)))

    def start(self, port: int = 0) -> int:
        ready = threading.Event()

        def run():
            self._loop = asyncio.new_event_loop()

            async def main():
                self._server = await serve(self._handler, "127.0.0.1", port, max_size=None, compression=None)
                self.port = self._server.sockets[0].getsockname()[1]
                ready.set()
                await self._server.wait_closed()

            self._loop.run_until_complete(main())
            self._loop.close()

        self._thread = threading.Thread(target=run, name="rosbridge-stub", daemon=True)
        self._thread.start()
        assert ready.wait(5), "the stub did not start"
        return self.port

    def stop(self) -> None:
        if self._server is not None:
            self._loop.call_soon_threadsafe(self._server.close)
            self._thread.join(5)
            assert not self._thread.is_alive()
            self._server = None

    def ops_of(self, op: str, connection: int | None = None) -> list[dict]:
        return [o for n, o in list(self.ops) if o.get("op") == op and (connection is None or n == connection)]

    def connections(self) -> set[int]:
        return {n for n, _ in list(self.ops)}
