// Validates glb files with Khronos gltf-validator (npm): exit 1 on any error.
// Usage: node tools/gltf-validate/validate.js FILE.glb
const fs = require('fs');
const validator = require('gltf-validator');
const path = process.argv[2];
validator.validateBytes(new Uint8Array(fs.readFileSync(path)), { uri: path }).then((r) => {
  const i = r.issues;
  console.log(`${path}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos`);
  for (const m of i.messages.filter((m) => m.severity <= 1).slice(0, 20)) console.log(`  ${m.code} ${m.pointer || ''} ${m.message}`);
  process.exit(i.numErrors > 0 ? 1 : 0);
}).catch((e) => { console.error(e); process.exit(2); });
