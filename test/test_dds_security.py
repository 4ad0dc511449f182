"""
What DDS-Security these wheels have: none (the evidence behind the README's threat model).

An SROS2-style keystore (identity CA, enclave certificate, signed governance and
permissions, made with ``openssl`` as ``ros2 security`` would) is set up, and

* with ``ROS_SECURITY_ENABLE=true`` / ``ROS_SECURITY_STRATEGY=Enforce`` rmw_fastrtps
  refuses to create a node: its Fast DDS was built without ``-DSECURITY=ON``;
* a Fast DDS XML profile that asks for the security plug-ins directly is accepted and
  silently ignored: a participant without any security receives what a "secured" one
  publishes.

Should a later wheel have the plug-ins, the first test fails: then ``rlses run --secure``
(a generated keystore per run) becomes possible.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from conftest import TIMEOUT
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.skipif(shutil.which('openssl') is None,
                                                  reason='needs openssl for the keystore')]

GOVERNANCE = """<?xml version="1.0" encoding="UTF-8"?>
<dds><domain_access_rules><domain_rule>
  <domains><id_range><min>0</min><max>232</max></id_range></domains>
  <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
  <enable_join_access_control>true</enable_join_access_control>
  <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
  <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
  <rtps_protection_kind>SIGN</rtps_protection_kind>
  <topic_access_rules><topic_rule><topic_expression>*</topic_expression>
    <enable_discovery_protection>true</enable_discovery_protection>
    <enable_liveliness_protection>true</enable_liveliness_protection>
    <enable_read_access_control>true</enable_read_access_control>
    <enable_write_access_control>true</enable_write_access_control>
    <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
    <data_protection_kind>ENCRYPT</data_protection_kind>
  </topic_rule></topic_access_rules>
</domain_rule></domain_access_rules></dds>
"""
PERMISSIONS = """<?xml version="1.0" encoding="UTF-8"?>
<dds><permissions><grant name="/rlses"><subject_name>CN=rlses</subject_name>
  <validity><not_before>2020-01-01T00:00:00</not_before>
    <not_after>2040-01-01T00:00:00</not_after></validity>
  <allow_rule><domains><id_range><min>0</min><max>232</max></id_range></domains>
    <publish><topics><topic>*</topic></topics></publish>
    <subscribe><topics><topic>*</topic></topics></subscribe></allow_rule>
  <default>DENY</default></grant></permissions></dds>
"""


def openssl(*args):
    """Run openssl; fail the test with its output if it fails."""
    done = subprocess.run(['openssl', *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def make_keystore(root):
    """Create a keystore with the enclave /rlses under ``root``; return the enclave folder."""
    enclave = root / 'enclaves' / 'rlses'
    enclave.mkdir(parents=True)
    ca_key, ca = root / 'ca.key.pem', root / 'ca.cert.pem'
    openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', ca_key)
    openssl('req', '-x509', '-new', '-key', ca_key, '-subj', '/CN=rlses_ca', '-days', '3650',
            '-sha256', '-out', ca)
    for name in ('identity_ca.cert.pem', 'permissions_ca.cert.pem'):
        shutil.copy(ca, enclave / name)
    openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', enclave / 'key.pem')
    openssl('req', '-new', '-key', enclave / 'key.pem', '-subj', '/CN=rlses', '-out',
            root / 'req.csr')
    openssl('x509', '-req', '-in', root / 'req.csr', '-CA', ca, '-CAkey', ca_key,
            '-CAcreateserial', '-days', '3650', '-sha256', '-out', enclave / 'cert.pem')
    for name, text in (('governance', GOVERNANCE), ('permissions', PERMISSIONS)):
        (enclave / f'{name}.xml').write_text(text)
        openssl('smime', '-sign', '-text', '-in', enclave / f'{name}.xml', '-out',
                enclave / f'{name}.p7s', '-signer', ca, '-inkey', ca_key)
    return enclave


NODE = """
import rclpy
rclpy.init()
node = rclpy.create_node('secure_probe')
print('created', node.get_fully_qualified_name())
"""

PUBSUB = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node(sys.argv[1])
got = []
if sys.argv[1] == 'talker':
    pub = node.create_publisher(String, 'secret', 10)
else:
    node.create_subscription(String, 'secret', lambda m: got.append(m.data), 10)
deadline = time.monotonic() + float(sys.argv[2])
while time.monotonic() < deadline and not got:
    if sys.argv[1] == 'talker':
        pub.publish(String(data='hello'))
    rclpy.spin_once(node, timeout_sec=0.05)
print('received', got[:1])
"""


def test_rmw_fastrtps_refuses_sros2_security(ros_env, tmp_path):
    enclave = make_keystore(tmp_path / 'keystore')
    env = dict(ros_env, ROS_SECURITY_KEYSTORE=str(tmp_path / 'keystore'),
               ROS_SECURITY_ENCLAVE_OVERRIDE='/rlses', ROS_SECURITY_ENABLE='true',
               ROS_SECURITY_STRATEGY='Enforce')
    assert (enclave / 'permissions.p7s').stat().st_size > 0
    done = subprocess.run([sys.executable, '-c', NODE], env=env, capture_output=True,
                          text=True, timeout=TIMEOUT)
    assert done.returncode != 0 and 'created' not in done.stdout
    assert "This Fast DDS version doesn't have the security libraries" in done.stderr


def test_a_security_profile_is_ignored_and_data_flows_in_the_clear(ros_env, tmp_path):
    enclave = make_keystore(tmp_path / 'keystore')
    properties = {
        'dds.sec.auth.plugin': 'builtin.PKI-DH',
        'dds.sec.auth.builtin.PKI-DH.identity_ca': enclave / 'identity_ca.cert.pem',
        'dds.sec.auth.builtin.PKI-DH.identity_certificate': enclave / 'cert.pem',
        'dds.sec.auth.builtin.PKI-DH.private_key': enclave / 'key.pem',
        'dds.sec.access.plugin': 'builtin.Access-Permissions',
        'dds.sec.access.builtin.Access-Permissions.permissions_ca':
            enclave / 'permissions_ca.cert.pem',
        'dds.sec.access.builtin.Access-Permissions.governance': enclave / 'governance.p7s',
        'dds.sec.access.builtin.Access-Permissions.permissions': enclave / 'permissions.p7s',
        'dds.sec.crypto.plugin': 'builtin.AES-GCM-GMAC'}
    items = ''.join(f'<property><name>{k}</name><value>'
                    f'{"file://" + str(v) if isinstance(v, Path) else v}</value></property>'
                    for k, v in properties.items())
    profile = tmp_path / 'secure.xml'
    profile.write_text(
        '<?xml version="1.0" encoding="UTF-8" ?><profiles xmlns="http://www.eprosima.com/'
        'XMLSchemas/fastRTPS_Profiles"><participant profile_name="secure" '
        'is_default_profile="true"><rtps><propertiesPolicy><properties>' + items +
        '</properties></propertiesPolicy></rtps></participant></profiles>')
    secured = dict(ros_env, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    plain = {k: v for k, v in ros_env.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'}
    talker = subprocess.Popen([sys.executable, '-c', PUBSUB, 'talker', str(TIMEOUT)],
                              env=secured, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        listener = subprocess.run([sys.executable, '-c', PUBSUB, 'listener', str(TIMEOUT)],
                                  env=plain, capture_output=True, text=True, timeout=TIMEOUT * 2)
    finally:
        talker.terminate()
        talker.communicate(timeout=TIMEOUT)
    assert "received ['hello']" in listener.stdout, listener.stderr
    assert os.path.exists(profile)
