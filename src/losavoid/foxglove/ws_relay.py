"""Foxglove's WebSocket protocol under both of its subprotocol names.

foxglove-sdk's server accepts only clients that offer the subprotocol ``foxglove.sdk.v1``;
older Foxglove builds, Lichtblick and Foxglove's own JavaScript client
(``@foxglove/ws-protocol``) offer ``foxglove.websocket.v1`` and get HTTP 400. The messages are
the same protocol (the SDK's is the ws-protocol v1 spec), so ``SubprotocolRelay`` listens on
the public address, accepts either name, and relays each client's frames, text and binary as
they are, to the SDK's server on a loopback port of its own (offering ``foxglove.sdk.v1``
there), and the server's back. A client that offers neither name is refused (close code 1002).

The relay runs an asyncio loop (``websockets``) on a daemon thread; ``stop()`` ends it and
every relayed connection.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
UPSTREAM_SUBPROTOCOL = "foxglove.sdk.v1"


class RelayError(RuntimeError):
    """The relay could not listen (address in use, permission)."""


class SubprotocolRelay:
    """Serve ``host:port`` (0 picks a free port: read ``port``) relaying to ``upstream_port``."""

    def __init__(self, host: str, port: int, upstream_port: int):
        self.upstream = f"ws://127.0.0.1:{int(upstream_port)}"
        self.clients = 0  # connections relayed so far
        self._loop = asyncio.new_event_loop()
        self._server = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(host, int(port)), name="foxglove-relay", daemon=True
        )
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise RelayError(f"cannot serve on {host}:{port} ({self._error})") from self._error
        if self._server is None:
            raise RelayError(f"cannot serve on {host}:{port} (no answer in 10 s)")

    @property
    def port(self) -> int:
        return int(next(iter(self._server.sockets)).getsockname()[1])

    def _run(self, host: str, port: int) -> None:
        from websockets.asyncio.server import serve

        asyncio.set_event_loop(self._loop)

        def select(_conn, offered):
            for name in offered:
                if name in SUBPROTOCOLS:
                    return name
            return None

        async def start():
            return await serve(
                self._relay,
                host,
                port,
                subprotocols=list(SUBPROTOCOLS),
                select_subprotocol=select,
                compression=None,
                max_size=None,
                ping_interval=None,
            )

        try:
            self._server = self._loop.run_until_complete(start())
        except BaseException as err:  # reported to the constructor's caller
            self._error = err
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()
        self._server.close()
        with contextlib.suppress(Exception):
            self._loop.run_until_complete(self._server.wait_closed())
        self._loop.close()

    async def _relay(self, client) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        if client.subprotocol is None:
            await client.close(1002, f"offer one of the subprotocols {', '.join(SUBPROTOCOLS)}")
            return
        self.clients += 1
        async with connect(
            self.upstream,
            subprotocols=[UPSTREAM_SUBPROTOCOL],
            compression=None,
            max_size=None,
            ping_interval=None,
            open_timeout=5,
        ) as server:

            async def pump(src, dst):
                with contextlib.suppress(ConnectionClosed):
                    async for message in src:
                        await dst.send(message)
                await dst.close()

            await asyncio.gather(pump(client, server), pump(server, client))

    def stop(self) -> None:
        """Close the listening socket and every relayed connection; join the thread."""
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)
