"""A client of the Foxglove WebSocket protocol for tests: ``websockets`` and ``protobuf``.

Connects with the protocol's subprotocol, subscribes to the advertised channels asked for,
and decodes each message with the schema the server advertised: protobuf channels (the
``foxglove.*`` schemas) from their FileDescriptorSet, JSON channels as JSON. Runs in a
thread, so a test can start the server's process and watch at once.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time

from patience import patience

# What foxglove-sdk 0.30.3 serves (it answers "foxglove.websocket.v1" with HTTP 400).
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscription


def _decoder(channel: dict):
    if channel["encoding"] == "json":
        return lambda data: json.loads(data)
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString


class Client:
    """Subscribes to ``topics`` on ``ws://host:port``; ``msgs[topic]``: (log time ns, decoded)."""

    def __init__(self, port: int, topics: list[str], host: str = "127.0.0.1") -> None:
        self.url = f"ws://{host}:{port}"
        self.topics = set(topics)
        self.msgs: dict[str, list] = {t: [] for t in topics}
        self.channels: dict[str, dict] = {}
        self.subscribed: set[str] = set()
        self.server_info: dict | None = None
        self.error: BaseException | None = None
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except Exception as exc:  # noqa: BLE001 - reported to the test
            self.error = exc

    async def _connect(self):
        import websockets

        end = time.monotonic() + 60.0
        while True:  # the server's process may still be starting
            try:
                return await websockets.connect(self.url, subprotocols=[SUBPROTOCOL],
                                                max_size=None)
            except OSError:
                if time.monotonic() > end:
                    raise
                await asyncio.sleep(0.1)

    async def _main(self) -> None:
        import websockets

        ws = await self._connect()
        subs: dict[int, tuple[str, object]] = {}
        try:
            while not self._stop:
                try:
                    raw = await asyncio.wait_for(ws.recv(), 0.1)
                except TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(raw, str):
                    msg = json.loads(raw)
                    if msg.get("op") == "serverInfo":
                        self.server_info = msg
                    elif msg.get("op") == "advertise":
                        new = []
                        for ch in msg["channels"]:
                            self.channels[ch["topic"]] = ch
                            if ch["topic"] in self.topics and ch["topic"] not in self.subscribed:
                                sid = len(subs) + 1
                                subs[sid] = (ch["topic"], _decoder(ch))
                                new.append({"id": sid, "channelId": ch["id"]})
                                self.subscribed.add(ch["topic"])
                        if new:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                elif raw and raw[0] == MESSAGE_DATA:
                    sid, log_time = struct.unpack_from("<IQ", raw, 1)
                    topic, decode = subs[sid]
                    self.msgs[topic].append((log_time, decode(bytes(raw[13:]))))
        finally:
            await ws.close()

    def wait_for(self, cond, timeout: float) -> bool:
        end = time.monotonic() + patience(timeout)
        while time.monotonic() < end:
            if self.error is not None:
                raise self.error
            if cond():
                return True
            time.sleep(0.02)
        return cond()

    def close(self) -> None:
        self._stop = True
        self._thread.join(5.0)
