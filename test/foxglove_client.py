# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
A Foxglove WebSocket client for the tests: the protocol as the Foxglove app speaks it.

A thread reads everything the server sends into lists and dicts; the test waits on them (a rig
test spins its executor meanwhile, :meth:`rig_harness.Harness.spin_until`).  Offers the
subprotocols ``foxglove.sdk.v1`` (foxglove-sdk 0.30) and ``foxglove.websocket.v1`` (older
servers).
"""

import json
import struct
import threading

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
# Binary opcodes, server to client and client to server.
MESSAGE_DATA, TIME, SERVICE_RESPONSE, PLAYBACK_STATE = 0x01, 0x02, 0x03, 0x05
CLIENT_MESSAGE, CLIENT_SERVICE_CALL, CLIENT_PLAYBACK_CONTROL = 0x01, 0x02, 0x03
PLAY, PAUSE = 0, 1


class FoxgloveClient:
    """One connection; what arrived is in the attributes below (appended by the reader)."""

    def __init__(self, port, host='127.0.0.1'):
        # legacy=True: a connection object to keep (websockets' documented way besides `with`)
        self.ws = connect(f'ws://{host}:{port}', subprotocols=SUBPROTOCOLS, open_timeout=10,
                          max_size=None, legacy=True)
        self.server_infos = []
        self.channels = {}          # channel id -> advertised channel (dict)
        self.services = {}          # service name -> advertised service (dict)
        self.messages = {}          # topic -> [(log_time, payload bytes)]
        self.times = []
        self.statuses = []          # status messages (dict)
        self.parameter_values = []  # parameterValues messages (dict)
        self.responses = {}         # call id -> response payload bytes
        self.failures = {}          # call id -> failure message
        self.playback_states = []   # (status, current_time, speed, did_seek, request_id)
        self.received = 0           # binary messages of any kind
        self._subscriptions = {}    # subscription id -> topic
        self._next_id = 1
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def close(self):
        """Close the connection and wait for the reader."""
        self.ws.close()
        self._reader.join(timeout=5.0)

    def _new_id(self):
        with self._lock:
            self._next_id += 1
            return self._next_id

    # ---------------------------------------------------------------- reading

    def _read(self):
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    self._on_json(json.loads(frame))
                else:
                    self._on_binary(frame)
        except ConnectionClosed:
            pass

    def _on_json(self, msg):
        op = msg['op']
        if op == 'serverInfo':
            self.server_infos.append(msg)
        elif op == 'advertise':
            self.channels.update({c['id']: c for c in msg['channels']})
        elif op == 'advertiseServices':
            self.services.update({s['name']: s for s in msg['services']})
        elif op == 'status':
            self.statuses.append(msg)
        elif op == 'parameterValues':
            self.parameter_values.append(msg)
        elif op == 'serviceCallFailure':
            self.failures[msg['callId']] = msg['message']

    def _on_binary(self, frame):
        self.received += 1
        opcode = frame[0]
        if opcode == MESSAGE_DATA:
            subscription, log_time = struct.unpack_from('<IQ', frame, 1)
            topic = self._subscriptions.get(subscription)
            self.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))
        elif opcode == TIME:
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        elif opcode == SERVICE_RESPONSE:
            _, call, length = struct.unpack_from('<III', frame, 1)
            self.responses[call] = bytes(frame[13 + length:])
        elif opcode == PLAYBACK_STATE:
            status, current, speed, did_seek, length = struct.unpack_from('<BQf?I', frame, 1)
            request = frame[19:19 + length].decode() or None
            self.playback_states.append((status, current, speed, did_seek, request))

    # ---------------------------------------------------------------- asking

    def channel_id(self, topic):
        """Return the id of the advertised channel of ``topic``."""
        return next(i for i, c in self.channels.items() if c['topic'] == topic)

    def subscribe(self, topics=None):
        """Subscribe to these topics (None: every advertised channel)."""
        wanted = [i for i, c in self.channels.items() if topics is None or c['topic'] in topics]
        subscriptions = []
        for channel in wanted:
            sid = self._new_id()
            self._subscriptions[sid] = self.channels[channel]['topic']
            subscriptions.append({'id': sid, 'channelId': channel})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))
        return len(subscriptions)

    def advertise(self, topic, schema_name, encoding='cdr'):
        """Advertise a client channel; return its id."""
        cid = self._new_id()
        self.ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': cid, 'topic': topic, 'encoding': encoding, 'schemaName': schema_name}]}))
        return cid

    def publish(self, channel, payload):
        """Send one message on an advertised client channel."""
        self.ws.send(bytes([CLIENT_MESSAGE]) + struct.pack('<I', channel) + payload)

    def get_parameters(self, names=()):
        """Ask for parameters; return the request id."""
        rid = f'get-{self._new_id()}'
        self.ws.send(json.dumps({'op': 'getParameters', 'parameterNames': list(names),
                                 'id': rid}))
        return rid

    def set_parameters(self, values, types=None):
        """Set parameters ({name: value}); return the request id."""
        rid = f'set-{self._new_id()}'
        types = types or {}
        parameters = [{'name': n, 'value': v, **({'type': types[n]} if n in types else {})}
                      for n, v in values.items()]
        self.ws.send(json.dumps({'op': 'setParameters', 'parameters': parameters, 'id': rid}))
        return rid

    def answer(self, request_id):
        """Return the parameterValues answering ``request_id`` ({name: value}), or None."""
        for msg in self.parameter_values:
            if msg.get('id') == request_id:
                return {p['name']: p.get('value') for p in msg['parameters']}
        return None

    def call(self, service, payload, encoding='cdr'):
        """Call a service by name; return the call id."""
        call = self._new_id()
        sid = self.services[service]['id']
        self.ws.send(bytes([CLIENT_SERVICE_CALL]) + struct.pack('<III', sid, call, len(encoding))
                     + encoding.encode() + payload)
        return call

    def playback(self, command, speed=1.0, seek=None, request_id='r'):
        """Send a playback control request (PLAY or PAUSE, optionally a seek in ns)."""
        rid = request_id.encode()
        self.ws.send(bytes([CLIENT_PLAYBACK_CONTROL]) + struct.pack(
            '<Bf?QI', command, speed, seek is not None, seek or 0, len(rid)) + rid)
