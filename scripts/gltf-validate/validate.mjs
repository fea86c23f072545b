#!/usr/bin/env node
// Validates glTF/GLB files with the Khronos glTF validator: prints each file's counts of errors,
// warnings, infos and hints, then its issues, and exits 1 when any file has an error.
// Usage: node scripts/gltf-validate/validate.mjs FILE.glb [FILE...]   (--json: the full reports)
import { readFile } from 'node:fs/promises';
import { createRequire } from 'node:module';
import path from 'node:path';

const validator = createRequire(import.meta.url)('gltf-validator');
const args = process.argv.slice(2);
const json = args.includes('--json');
const files = args.filter((a) => a !== '--json');
if (files.length === 0) {
  console.error('usage: validate.mjs FILE.glb [FILE...] [--json]');
  process.exit(2);
}
let failed = false;
for (const file of files) {
  let bytes;
  try {
    bytes = await readFile(file);
  } catch (e) {
    console.error(`${file}: cannot read: ${e.message}`);
    failed = true;
    continue;
  }
  const report = await validator.validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: 200,
    externalResourceFunction: (uri) =>
      readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const i = report.issues;
  if (json) {
    console.log(JSON.stringify(report, null, 2));
  } else {
    console.log(`${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
    const severity = ['error', 'warning', 'info', 'hint'];
    for (const m of i.messages) {
      console.log(`  ${severity[m.severity]} ${m.code} at ${m.pointer ?? m.offset ?? ''}: ${m.message}`);
    }
  }
  if (i.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
