"""Foxglove in one place: the scene and plot channels of a run (``scene``), the layout file
(``layout``), a run served live (``live_run``), the WebSocket relay that also speaks
``foxglove.websocket.v1`` (``ws_relay``) and a camera run's image and detection channels
(``camera``). Inside these modules ``import foxglove`` is Foxglove's own SDK."""
