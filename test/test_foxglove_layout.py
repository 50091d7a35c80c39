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
config/foxglove_layout.json against what the rig serves.

The layout is Foxglove's layout file (as its "Export layout" writes it: ``configById`` and the
``layout`` tree of panel ids).  Every panel in the tree is configured, every topic it names is
one the rig serves, every message path names a field of that topic's type, what it publishes
is of the input's type, and what it calls is one of the rig's services.
"""

import json

import pytest
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.rig import messages
from stickslip_ros.sessions import type_name

LAYOUT_PANELS = ('Plot', 'StateTransitions', 'RosOut', 'DiagnosticStatusPanel',
                 'DiagnosticSummary', 'Parameters', 'Publish', 'CallService', 'Tab')
TOPICS = {t.resolve(): t.type for t in messages.OUTPUT_TOPICS}
INPUTS = {s.topic.resolve(): s.topic.type for s in messages.INPUT_TOPICS}
EVENT_LOG = messages.EVENTS_TOPIC.resolve() + '_log'       # foxglove.Log, no ROS type
SERVICES = {'/rig/reset': Trigger, '/rig/pause': SetBool, '/rig/step': Trigger,
            '/rig/record': SetBool}


@pytest.fixture(scope='module')
def layout(repo_root):
    with open(repo_root / 'config' / 'foxglove_layout.json', encoding='utf-8') as f:
        return json.load(f)


def panel_ids(node, config):
    """Yield the panel ids of a layout tree, those inside tabs too."""
    if isinstance(node, str):
        yield node
        if node.startswith('Tab!'):
            for tab in config[node]['tabs']:
                yield from panel_ids(tab['layout'], config)
        return
    assert set(node) >= {'first', 'second', 'direction'}
    assert node['direction'] in ('row', 'column')
    yield from panel_ids(node['first'], config)
    yield from panel_ids(node['second'], config)


def field_of(path):
    """Return (topic, type, field) of a message path like /rig/xi2_dot.data."""
    topic, _, field = path.partition('.')
    return topic, TOPICS[topic], field


def test_every_panel_in_the_tree_is_configured(layout):
    config = layout['configById']
    ids = list(panel_ids(layout['layout'], config))
    assert sorted(ids) == sorted(config)
    assert {i.split('!')[0] for i in ids} <= set(LAYOUT_PANELS)


def test_the_plots_and_the_phase_read_fields_the_rig_publishes(layout):
    config = layout['configById']
    series = {p['value'] for key, c in config.items()
              if key.split('!')[0] in ('Plot', 'StateTransitions') for p in c['paths']}
    assert series == {'/rig/xi2_dot.data', '/rig/drive_velocity.data', '/rig/contact_force.data',
                      '/rig/xi1.data', '/rig/xi2.data', '/rig/phase.data',
                      # the instruments' readings, in the plots of the exact values
                      '/rig/measured/x2_dot.data', '/rig/measured/contact_force.data',
                      '/rig/measured/x1.data', '/rig/measured/x2.data'}
    for path in series:
        topic, msg_type, field = field_of(path)
        assert field in msg_type.get_fields_and_field_types(), path
    assert config['StateTransitions!phase']['paths'][0]['value'] == '/rig/phase.data'


def test_each_measured_value_is_plotted_against_its_exact_value(layout):
    config = layout['configById']
    plots = [{p['value'] for p in c['paths']} for key, c in config.items()
             if key.startswith('Plot!')]
    for exact, measured in (('xi2_dot', 'x2_dot'), ('contact_force', 'contact_force'),
                            ('xi1', 'x1'), ('xi2', 'x2')):
        assert any({f'/rig/{exact}.data', f'/rig/measured/{measured}.data'} <= p
                   for p in plots), measured


def test_the_event_log_and_the_diagnostics_are_the_rigs(layout):
    config = layout['configById']
    assert config['RosOut!events']['topicToRender'] == EVENT_LOG
    for key in ('DiagnosticStatusPanel!rig', 'DiagnosticSummary!all'):
        assert config[key]['topicToRender'] == messages.DIAGNOSTICS_TOPIC.resolve()
    # The status stickslip_ros.ros.rig_diagnostics publishes for the node /rig.
    assert config['DiagnosticStatusPanel!rig']['selectedName'] == 'rig: real-time loop'
    assert config['DiagnosticStatusPanel!rig']['selectedHardwareId'] == \
        'stickslip_ros virtual friction rig'


def test_what_the_layout_sends_is_an_input_or_a_service_of_the_rig(layout):
    for key, c in layout['configById'].items():
        if key.startswith('Publish!'):
            msg_type = INPUTS[c['topicName']]
            assert c['datatype'] == type_name(msg_type)
            assert set(json.loads(c['value'])) <= set(msg_type.get_fields_and_field_types())
        elif key.startswith('CallService!'):
            request = SERVICES[c['serviceName']].Request
            assert set(json.loads(c['requestPayload'])) <= set(
                request.get_fields_and_field_types())
