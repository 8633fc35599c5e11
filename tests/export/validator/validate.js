#!/usr/bin/env node
// Validates one glTF 2.0 asset (.glb, or .gltf with its external files beside it) with the
// Khronos glTF validator and prints a one-line summary plus every message.
// Usage: node validate.js FILE [--json REPORT.json]
// Exit: 0 when the report has 0 errors (warnings and infos are printed, not fatal), 1 on errors,
// 2 on usage or I/O problems.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main(argv) {
  if (argv.length < 1) {
    console.error('usage: node validate.js FILE [--json REPORT.json]');
    return 2;
  }
  const file = argv[0];
  const jsonIndex = argv.indexOf('--json');
  const jsonOut = jsonIndex >= 0 ? argv[jsonIndex + 1] : undefined;
  let bytes;
  try {
    bytes = new Uint8Array(fs.readFileSync(file));
  } catch (e) {
    console.error(`${file}: cannot read: ${e.message}`);
    return 2;
  }
  const dir = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 1000,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(dir, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  const issues = report.issues;
  for (const m of issues.messages) {
    const sev = ['error', 'warning', 'info', 'hint'][m.severity] || String(m.severity);
    console.log(`${sev} ${m.code} ${m.pointer || ''}: ${m.message}`);
  }
  console.log(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
              `${issues.numInfos} infos, ${issues.numHints} hints (gltf-validator ` +
              `${report.validatorVersion})`);
  if (jsonOut) fs.writeFileSync(jsonOut, JSON.stringify(report, null, 2));
  return issues.numErrors > 0 ? 1 : 0;
}

main(process.argv.slice(2)).then(
  (code) => process.exit(code),
  (err) => {
    console.error(`validation failed: ${err}`);
    process.exit(2);
  });
